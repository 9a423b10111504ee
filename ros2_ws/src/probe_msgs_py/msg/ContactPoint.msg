# One candidate contact point on the object surface.
# Units follow REP 103 (SI): metres. Frame: the object frame O (origin at the centre of mass).

uint32 id                        # 1..n_c, as used in grasps (0 means "idle", never a contact id)
geometry_msgs/Point point        # contact position, object frame [m]
geometry_msgs/Vector3 normal     # unit outward surface normal, object frame [-]
