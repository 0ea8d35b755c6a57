# wallfollow.inc - models shared by the wallfollow built-in worlds (Stage 4 worldfile syntax).
#
# floorplan  : the building, loaded from an 8-bit bitmap (black = wall) at 0.02 m per pixel.
# sicklaser  : a SICK LMS200 laser as used in the paper, 181 beams over 180 degrees, 8 m range.
# pioneer3dx : a Pioneer 3DX differential-drive base with its real footprint.

define floorplan model
(
  color "gray30"

  # The bitmap carries the walls; no extra bounding box around it.
  boundary 0

  gui_nose 0
  gui_grid 0
  gui_move 0
  gui_outline 0

  # Walls stop the robot and reflect the laser.
  obstacle_return 1
  ranger_return 1
  gripper_return 0
  fiducial_return 0
)

define sicklaser ranger
(
  color "blue"
  size [ 0.156 0.155 0.19 ]

  # LMS200: 181 readings, one per degree, from -90 to +90 degrees about the mount's heading.
  sensor( range [ 0.0 8.0 ] fov 180 samples 181 )
)

define pioneer3dx position
(
  color "red"
  drive "diff"
  gui_nose 1
  obstacle_return 1
  ranger_return 0.5
  blob_return 1

  # Ground-truth pose, as a simulation experiment needs no localisation.
  localization "gps"
  localization_origin [ 0 0 0 0 ]

  # Footprint of the real robot; its centre of rotation sits behind the centre of area.
  size [ 0.511 0.4 0.22 ]
  origin [ -0.04465 0 0 0 ]
  mass 23.0

  # [xmin xmax ymin ymax zmin zmax amin amax] in m/s and deg/s.
  velocity_bounds [ -0.5 0.5 0 0 0 0 -90 90 ]

  block( points 8 point[0] [-0.2 0.12] point[1] [-0.2 -0.12] point[2] [-0.12 -0.2555] point[3] [0.12 -0.2555] point[4] [0.2 -0.12] point[5] [0.2 0.12] point[6] [0.12 0.2555] point[7] [-0.12 0.2555] z [0 0.22] )
)
