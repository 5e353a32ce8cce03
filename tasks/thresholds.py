"""Every success threshold and episode limit of the benchmark, in one place (metres)."""

from __future__ import annotations

# l1: put an object at a named place
PLACE_TOLERANCE = 0.08  # within this of a corner or edge point
CENTER_PLACE_TOLERANCE = 0.10  # ... or of the centre
POINT_TOLERANCE = 0.04  # within this of a table point (l2): half a block's gap to a neighbour
# t1: push a block to the other block of the same colour
BLOCK_TO_BLOCK = 0.05  # centre distance
# t2: sort blocks by colour into corners
SORT_TOLERANCE = 0.08  # every block within this of its colour's corner
SORT_SETTLED = SORT_TOLERANCE - 0.005  # planners leave a block this close alone (margin for drift)
SQUAT_RADIUS = 0.15  # a block this close to another colour's corner is in its way
# t3: push the left blocks together, leave the right ones alone
CLUSTER_DIAMETER = 0.12  # largest pairwise centre distance among the left blocks
UNMOVED = 0.05  # a block counts as unmoved when it ends within this of where it began
# constraints
UNTOUCHED = 0.02  # a "do not touch" object may drift this much (contact from neighbours)
MAX_STACK_HEIGHT = 2  # "never more than two high"
CENTER_CLEAR_RADIUS = 0.10  # "keep the centre clear": no object centre this close to it
# relative placement and references ("left of the cube", "next to the bowl"), tasks.relations
RELATION_MARGIN_XY = 0.02  # "left of" etc.: at least this much further along the axis
NEXT_TO_GAP = 0.05  # "next to": bounding circles at most this far apart
BETWEEN_SLACK = 0.06  # "between": at most this far off the line joining the two anchors
RELATIVE_GAP = 0.02  # a relative target point keeps this much room around the object
LITTLE_MOVE = 0.08  # "nudge it a bit": this far (twice POINT_TOLERANCE, so it shows), or less
PARTWAY_SHRINK = (1.0, 0.75, 0.5)  # ... or these shares of it, where something stands in the way
# question answering: keep sampled scenes clear of ambiguous geometry
SIDE_MARGIN = 0.02  # q2: object centre at least this far from the left/centre/right band edges
CENTER_BAND = 0.08  # q2: |x| below this is "center"
RELATION_MARGIN = 0.04  # q3: the two objects differ by at least this along the asked axis
# t3 scenes: blocks keep this far from the left/right divide so sides are unambiguous
SIDE_DIVIDE_MARGIN = 0.04
# step budgets, counted in skills
QA_STEP_BUDGET = 0
GRASP_STEP_BUDGET = 8
STACK_STEP_BUDGET = 10
PLACE_STEP_BUDGET = 10
PUSH_STEP_BUDGET = 6
SORT_STEP_BUDGET_PER_BLOCK = 3
CLUSTER_STEP_BUDGET_PER_BLOCK = 3
TIDY_STEP_BUDGET_PER_OBJECT = 3
