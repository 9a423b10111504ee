# Size and provenance of the manipulation graph a plan was searched on.

string sampling                  # "octa" or "ico"
int32 generations                # number of generations N of the SO(3) sampling
bool adhesion                    # true: worst-case adhesion model on gait edges
uint32 contacts                  # number of contact points n_c
uint32 orientations              # sampled orientations (home included)
uint32 elementary_rotations      # directed adjacencies between sampled orientations
uint64 nodes                     # (orientation, eligible grasp) nodes
uint64 rotation_edges            # directed rotation edges
uint64 gait_edges                # directed finger-gaiting (re-grasping) edges
float64 build_time               # time to build the graph, or to load it from cache [s]
bool from_cache                  # true when the graph was loaded from the on-disk cache
