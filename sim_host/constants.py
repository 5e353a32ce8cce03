"""Every tuning number of the simulator, in one place.

Frame (used everywhere in sim_host): +x = right, +y = top (away from the viewer), +z = up.
The origin is the centre of the table *surface*, so z = 0 is the table top. SI units: metres,
seconds, kilograms, radians; yaw is measured about +z from +x.
"""

from __future__ import annotations

# --- table and workspace -------------------------------------------------------------------
TABLE_HALF_X = 0.40  # table spans x in [-0.40, 0.40]
TABLE_HALF_Y = 0.30  # table spans y in [-0.30, 0.30]
TABLE_THICKNESS = 0.04
TABLE_EDGE_MARGIN = 0.03  # an object's footprint must stay this far inside the table edge
REGION_INSET = 0.08  # corner / edge-midpoint region points sit this far inside the edge
FLOOR_Z = -0.50  # a floor catches whatever falls off the table
OFF_TABLE_Z = -0.05  # an object whose centre is below this has fallen off the table
MAX_PUSH_SPEED = 3.0  # m/s: an outside push faster than this is refused (a hard shove ~1)

# --- physics -------------------------------------------------------------------------------
TIMESTEP = 0.004  # s; implicitfast integrator
CONTROL_STEPS = 2  # physics steps per control tick (controller runs at 125 Hz)
SOLVER_ITERATIONS = 30
SOLVER_LS_ITERATIONS = 8
IMPRATIO = 3.0  # pyramidal cones; > 1 stops slow slip (creep) of held round objects
OBJECT_FRICTION = (0.7, 0.005, 0.0001)  # sliding, torsional, rolling
ROUND_FRICTION = (0.7, 0.01, 0.003)  # round objects get rolling friction so they come to rest
TABLE_FRICTION = (0.5, 0.005, 0.0001)
FINGER_FRICTION = (1.5, 0.02, 0.0001)  # combined by max with the object's
FINGER_SOLREF = (0.008, 1.0)  # stiffer contact at the fingers (time constant >= 2 * TIMESTEP)
OBJECT_SOLREF = (0.01, 1.0)
BLOCK_DENSITY = 600.0  # kg/m^3, wood-like
OBJECT_DENSITY = 400.0
RECEPTACLE_DENSITY = 900.0

# --- hand (an abstract gantry arm: slide x/y/z + yaw hinge, all position servos) -------------
HAND_MASS = 0.4
FINGER_MASS = 0.05
HAND_KP = 3000.0  # N/m for x, y, z
HAND_KV = 75.0  # N s/m servo damping (inside the force limit), about critical for HAND_MASS
HAND_JOINT_DAMPING = 2.0  # passive joint damping
HAND_FORCE_LIMIT = 25.0  # N; lets the hand stall on obstacles instead of crushing them
YAW_KP = 5.0  # N m/rad
YAW_KV = 0.35
YAW_JOINT_DAMPING = 0.01
YAW_ARMATURE = 0.005
YAW_TORQUE_LIMIT = 2.0
HAND_RANGE_X = (-0.48, 0.48)
HAND_RANGE_Y = (-0.38, 0.38)
HAND_RANGE_Z = (0.0, 0.40)
HAND_RANGE_YAW = (-3.5, 3.5)
HOME = (0.0, -0.26, 0.18)  # TCP parking point: front edge, above everything

FINGER_HALF_THICKNESS = 0.005  # along the squeeze axis (hand x)
FINGER_HALF_WIDTH = 0.015  # along hand y
FINGER_TIP_DEPTH = 0.012  # fingertip sits this far below the TCP
FINGER_REACH = 0.045  # palm underside sits this far above the TCP
PALM_HALF = (0.025, 0.02, 0.01)
MAX_FINGER_OPENING = 0.065  # per finger; the gap opens to at most 2x this
FINGER_KP = 1000.0
FINGER_DAMPING = 40.0
FINGER_ARMATURE = 0.01
FINGER_FORCE = 10.0  # N per finger when squeezing
FINGER_CLOSE_TARGET = -0.02  # set-point past closed, so the squeeze saturates at FINGER_FORCE

# --- controller ----------------------------------------------------------------------------
TRAVEL_SPEED = 0.5  # m/s peak along a transit path
TRAVEL_ACCEL = 4.0  # m/s^2 peak
DESCEND_SPEED = 0.25
PLACE_SPEED = 0.15  # final part of a place descent
YAW_SPEED = 4.0  # rad/s peak
POSITION_TOLERANCE = 0.002  # m; a move has converged when within this ...
VELOCITY_TOLERANCE = 0.02  # ... and slower than this (m/s)
CONVERGE_TIMEOUT = 0.25  # s allowed after the path ends to converge
STALL_DISTANCE = 0.008  # m of servo lag that means the hand is blocked
FINGER_SETTLE_TIMEOUT = 0.35  # s to wait for fingers to open / close
FINGER_SETTLE_SPEED = 0.005  # m/s finger speed under which they have stopped
TRANSIT_CLEARANCE = 0.03  # m kept above every object top while travelling
TCP_MIN_Z = FINGER_TIP_DEPTH + 0.002  # lowest TCP: fingertips 2 mm above the table
TIP_MARGIN = 0.003  # fingertips stay this far above the surface a target rests on
PALM_CLEARANCE = 0.01  # palm stays this far above the top of a grasped object
GRASP_CLEARANCE = 0.012  # per side, between open finger and object before closing
LIFT_HEIGHT = 0.06  # a pick lifts the object at least this much
LIFT_CHECK = 0.02  # ... and counts as lifted when it rose at least this much
PLACE_GAP = 0.004  # a place releases the object this far above its support
RELEASE_OPENING = 0.015  # per side, extra finger opening on release
RETREAT_HEIGHT = 0.05  # after a release the hand rises this much
SETTLE_TIME_MAX = 0.6  # s; settle phases end early once everything is still
SETTLE_SPEED = 0.01  # m/s under which an object counts as still
SETTLE_TIME_MIN = 0.06
RESET_SETTLE_TIME = 0.3

# --- placement search ----------------------------------------------------------------------
PLACE_SEARCH_RADIUS = 0.07  # a place "at" lands within this of the point, or fails "no room"
PLACE_SEARCH_STEP = 0.01
PLACE_FREE_GAP = 0.015  # gap kept between footprints when choosing free room (fingers fit)
PLACE_AT_TOLERANCE = 0.03  # a place "at" succeeds when the object lands this close
RECEPTACLE_WALL_GAP = 0.012  # kept between an object and a receptacle wall
SAMPLE_GAP = 0.03  # gap between footprints in seeded random scenes
SAMPLE_TRIES = 400

# --- pushing -------------------------------------------------------------------------------
PUSH_SPEED = 0.2  # m/s
PUSH_MIN_SPEED = 0.04
PUSH_SLOWDOWN = 2.0  # 1/s: speed = clip(PUSH_SLOWDOWN * distance, MIN, MAX)
PUSH_LEAD = 0.02  # pusher set-point runs this far into the object
PUSH_APPROACH_GAP = 0.02  # pre-contact point this far behind the object
PUSH_LATERAL_LIMIT = 0.6  # re-approach when off the centre line by this fraction of width
PUSH_TOLERANCE = 0.015  # push to a region: centre within this of the point
PUSH_TOUCH_GAP = 0.004  # push to an object: aim for this gap between the two
PUSH_TOUCH_TOLERANCE = 0.012  # ... and succeed within this of touching
PUSH_CREEP_DISTANCE = 0.01  # past the boxes' estimate, keep pushing as if this far from contact
PUSH_TIME_MAX = 6.0  # s of pushing before giving up
PUSH_MAX_APPROACHES = 5
PUSH_GAIN_LATERAL = 8.0  # 1/s: steering speed per metre of the pusher's lateral error
PUSH_TARGET_MOVED = 0.005  # push to an object: stop once that object has moved this much
PUSH_BACK_OFF = 0.015  # the pusher backs off this far before lifting
PUSH_CORRIDOR_MARGIN = 0.01  # objects this close to the straight push path get routed around
PUSH_DETOUR_GAP = 0.03  # a waypoint passes an obstacle with this much room
PUSH_WAYPOINT_TOLERANCE = 0.03  # a waypoint counts as reached this close

# --- observation ---------------------------------------------------------------------------
SUPPORT_NORMAL_Z = 0.6  # a contact supports when its normal is this vertical
MAX_OBJECTS = 16
