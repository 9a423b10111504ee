# One step of a manipulation plan.
# Units follow REP 103 (SI): metres, newtons, radians. "world" is the cell's workspace
# frame (ManipulationPlan.header.frame_id). Orientations map object-frame vectors to world.
# Grasps list one contact id per probe 1..4 (index 0 = probe 1); 0 means the probe is idle.

uint8 KIND_ROTATE=0              # the three grasping probes rotate the object about axis
uint8 KIND_GAIT=1                # the idle probe attaches, then one grasping probe detaches
uint8 KIND_TRANSLATE=2           # all engaged probes translate the object by translation

uint8 kind
int32[4] grasp_before            # contact id per probe before the step (0 = idle)
int32[4] grasp_after             # contact id per probe after the step (= grasp_before unless gait)

geometry_msgs/Vector3 axis       # rotate: unit rotation axis, world frame [-]; zero otherwise
float64 angle                    # rotate: right-handed angle about axis [rad]; 0 otherwise
geometry_msgs/Quaternion orientation_before   # object->world before the step
geometry_msgs/Quaternion orientation_after    # object->world after: rot(axis, angle) * before
geometry_msgs/Vector3 translation             # translate: object displacement, world [m]
geometry_msgs/Point position_before           # object position c (origin of O), world [m]
geometry_msgs/Point position_after            # object position c after the step, world [m]

geometry_msgs/Point[4] tips_before  # probe tip positions before the step, world [m];
                                    # an idle probe's tip is its retracted position
geometry_msgs/Point[4] tips_after   # probe tip positions after the step, world [m]

geometry_msgs/Vector3[4] forces  # gait: force set-point of each probe on the object while the
                                 # detaching probe pulls off, world [N]
bool[4] force_valid              # false where forces[k] carries no set-point (idle, not a gait)

float64 cost                     # cost of this step [rad]: angle for rotate, g_g for gait
