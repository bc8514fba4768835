# wtkit scene configuration: randomisation ranges of the procedural turbine scene.
# Ranges are [min, max], sampled uniformly unless stated. See docs/scene.md.

turbine:  # main turbine
  # relative probability of the NREL 5-MW, IEA 3.4-MW and IEA 15-MW reference turbines
  reference_weights: [1.0, 1.0, 1.0]
  # probability that the blade planform blends two references (else one reference)
  blend_prob: 0.5
  # uniform scale factor applied to all reference dimensions
  scale: [0.85, 1.15]
  # extra factor on the tower height (hub height / rotor diameter varies)
  hub_height_factor: [0.92, 1.12]
  # blade precone, tips upwind (degrees)
  precone_deg: [2.5, 4.0]
  # shaft tilt, rotor nose up (degrees)
  tilt_deg: [5.0, 6.0]
  # blade pitch (degrees; 0 = operating, larger = towards feather)
  pitch_deg: [-2.0, 12.0]
  # probability that the blades are feathered (pitch 80-90 degrees, parked rotor)
  feather_prob: 0.1
  # rotor azimuth of blade 0 (degrees; three-fold symmetry makes [0, 120) complete)
  azimuth_deg: [0.0, 120.0]
  # probability of a white paint (RAL 9010/9016) instead of light grey RAL 7035
  white_prob: 0.3
  # relative per-channel jitter of the paint colour
  colour_jitter: 0.05
  # height of the yellow RAL 1023 transition piece above sea level (m)
  offshore_tp_height_m: [12.0, 18.0]

camera:  # camera placement
  # vertical field of view (degrees)
  fov_deg: [40.0, 90.0]
  # target apparent rotor diameter (pixels at the rendered size); sets the distance
  rotor_px: [40.0, 600.0]
  # sample rotor_px log-uniformly (more small, far turbines) instead of uniformly
  log_uniform_size: true
  # camera direction relative to the rotor axis (0 = in front, +-90 = side, 180 = rear)
  view_yaw_deg: [-180.0, 180.0]
  # camera elevation seen from the hub (degrees; < 0 looks up at the rotor)
  elevation_deg: [-15.0, 35.0]
  # look-at offset from the hub as a fraction of the rotor radius (off-centre/truncated rotors)
  target_jitter: [0.0, 0.8]
  # probability that the look-at point is moved down the tower
  tower_look_prob: 0.2
  # probability of a background image: the camera turns away from every turbine (no labels)
  background_prob: 0.03
  # camera roll jitter (degrees)
  roll_deg: [-4.0, 4.0]
  # lowest camera height above ground or sea (m)
  min_height_m: 2.0
  # highest camera height above ground or sea (m); far cameras get a flatter elevation
  max_height_m: 450.0
  # closest camera distance to the hub (m)
  min_distance_m: 20.0
  # probability of a blade close-up: the camera a few metres from a point on one blade
  blade_closeup_prob: 0.0
  # blade close-up: camera distance to the blade point (m)
  blade_closeup_distance_m: [4.0, 30.0]
  # blade close-up: the point's distance from the hub as a fraction of the rotor radius
  blade_closeup_span: [0.2, 1.0]
  # near clip plane (m)
  near_m: 0.5
  # far clip plane for the rendered bodies (m); ground and sky extend to the horizon
  far_m: 5000.0

light:  # sun and ambient light
  # sun elevation for clear/cloudy skies (degrees)
  sun_elevation_deg: [12.0, 70.0]
  # sun elevation for dusk skies (degrees)
  dusk_sun_elevation_deg: [2.0, 10.0]
  # ambient coefficient (0-1)
  ambient: [0.45, 0.7]
  # diffuse coefficient for a direct sun (overcast skies use a third of it)
  diffuse: [0.3, 0.6]
  # specular coefficient (matt paint: small)
  specular: [0.0, 0.08]
  # sun colour temperature for clear/cloudy skies (K); dusk is 2500-3500 K
  colour_temperature_k: [4500.0, 7000.0]
  # probability of pybullet shadows on the turbine itself (up to 4x render time)
  shadow_prob: 0.1
  # draw the turbines' shadows on the ground and sea (cheap; not under overcast)
  ground_shadows: true

sky:  # sky bank
  # relative probability of clear, overcast, dusk and cloudy skies
  kind_weights: [0.3, 0.25, 0.15, 0.3]
  # panoramas per sky kind in the preloaded bank
  bank_size: 6
  # seed of the sky and ground texture banks (fixed: the bank is part of the renderer)
  bank_seed: 0

environment:  # ground, sea, haze
  # probability of an offshore scene (sea, yellow transition piece); else onshore terrain
  offshore_prob: 0.5
  # meteorological visibility (km); haze extinction = 3.912 / visibility
  visibility_km: [6.0, 60.0]
  # sample the visibility log-uniformly
  haze_log_uniform: true
  # contrast of the fine land detail (scrub, stones, soil at full resolution); 0 = none
  ground_detail: [0.0, 0.0]
  # how far the land's colours turn from green fields to dry soil and scrub (0 = none, 1 = fully)
  dry_land: [0.0, 0.0]

distractors:  # other turbines
  # number of other turbines (inclusive integer range)
  count: [0, 5]
  # distance from the camera as a multiple of the main turbine's camera distance (background)
  distance_factor: [1.3, 8.0]
  # probability that one extra turbine stands between the camera and the main turbine
  occluder_prob: 0.15
  # probability that the farm's turbines share the main turbine's dimensions
  same_model_prob: 0.8
  # minimum ground distance between turbines in rotor diameters
  spacing_rotor_diameters: 3.0
  # yaw spread around the main turbine's yaw (the farm faces the same wind)
  yaw_jitter_deg: 8.0
  # give distractors collision shapes too (the main turbine always has them; costs ~3 ms each)
  collision_shapes: false

pylons:  # power lines (distractors)
  # probability that a power line on lattice pylons crosses the scene
  prob: 0.0
  # pylons along the line (inclusive integer range)
  count: [2, 6]
  # pylon height (m)
  height_m: [25.0, 60.0]
  # distance between neighbouring pylons (m)
  span_m: [150.0, 400.0]
  # ground distance from the camera to the middle of the line (m, log-uniform)
  distance_m: [60.0, 1500.0]
  # conductor sag at mid-span as a fraction of the span
  sag: [0.02, 0.05]

effects:  # sensor effects
  # apply the sensor effects at all
  enabled: true
  # probability of motion blur
  motion_blur_prob: 0.15
  # motion-blur kernel size range (odd pixels)
  motion_blur_px: [3, 9]
  # probability of defocus blur (~8 ms)
  defocus_prob: 0.03
  # defocus disc radius range (pixels)
  defocus_radius_px: [1, 3]
  # probability of ISO sensor noise (colour + luminance; ~19 ms)
  iso_noise_prob: 0.02
  # ISO noise intensity range
  iso_noise_intensity: [0.03, 0.15]
  # probability of Gaussian sensor noise (2-pixel grain, a window of a precomputed bank)
  gauss_noise_prob: 0.2
  # Gaussian noise standard deviation (fraction of 255)
  gauss_noise_std: [0.01, 0.04]
  # probability of brightness/contrast/saturation/hue jitter (~2 ms)
  colour_jitter_prob: 0.2
  # brightness jitter (+-fraction)
  brightness: 0.15
  # contrast jitter (+-fraction)
  contrast: 0.15
  # saturation jitter (+-fraction)
  saturation: 0.2
  # hue jitter (+-fraction of the hue circle)
  hue: 0.02
  # probability of a JPEG compression round trip (~1.6 ms)
  jpeg_prob: 0.2
  # JPEG quality range
  jpeg_quality: [50, 95]
  # probability of the camera's automatic exposure: the image scaled to a drawn mean luminance
  auto_exposure_prob: 0.0
  # auto exposure: target mean luminance (0-1)
  exposure_target: [0.37, 0.45]
  # auto exposure: contrast gain of the tone curve about the target
  tone_contrast: [1.0, 1.0]
