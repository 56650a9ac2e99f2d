# Nominal parameters of skytwin's quadrotor: AirSim's generic quad ("SimpleFlight" defaults), which
# the paper's twin model uses (Qu, Cui, Fu et al. 2024, Table 1 and eq. 1-2).
# This is the ONE file holding every nominal vehicle number; the twin and the estimators know only
# these. The simulated "real" vehicle draws its true parameters as errors on them (skytwin.vehicle.truth).
# Frames: body FLU (x forward, y left, z up), world ENU. SI units throughout.
#
# Sources:
#   [P]  paper Table 1 (rotor): C_T, rho, n_max, D, C_pow.
#   [A]  AirSim AirLib MultiRotorParams.hpp / RotorParams.hpp (setupFrameGenericQuad): mass, arm
#        length, body box, motor time constant 0.005 s, linear drag coefficient 1.3/4 = 0.325.
#   [D]  skytwin docs/DESIGN.md "Reference numbers": inertia, physics step 1.25 ms (800 Hz).

body:
  mass_kg: 1.0                    # [kg] total take-off mass [A]
  arm_length_m: 0.2275            # [m] centre to each rotor axis, X configuration at ±45° [A]
  box_size_m: [0.18, 0.11, 0.04]  # [m] body box x (forward), y (left), z (up) [A]
  # [kg·m²] principal inertia about body x, y, z [D]. AirSim computes it from a solid box of
  # 0.78 kg plus four 0.055 kg motor point masses at (±0.1609, ±0.1609, 0.025) m [A]; this is the result.
  inertia_kg_m2: [0.006721, 0.008041, 0.014279]
  rotor_height_m: 0.025           # [m] rotor disc plane above the body centre (geometry only) [A: 2.5 cm]

rotor:
  thrust_coefficient: 0.109919    # C_T [-] [P]
  power_coefficient: 0.040164     # C_pow [-] [P]
  max_speed_rev_s: 106.61112      # n_max [rev/s] (6396.667 rpm) [P]
  diameter_m: 0.2286              # D [m] (9 in propeller) [P]
  motor_time_constant_s: 0.005    # [s] first-order lag from command u to thrust [A]
  # Rotor order and spin (PX4 / AirSim quad-X): 1 front-right CCW, 2 back-left CCW,
  # 3 front-left CW, 4 back-right CW (seen from above). +1 = CCW.
  spin_direction: [1, 1, -1, -1]

environment:
  air_density_kg_m3: 1.225       # rho [kg/m³] ISA sea level [P]
  gravity_m_s2: 9.80665          # [m/s²] standard gravity (AirSim's value) [A]

drag:
  # Body drag F = -1/2·rho·C_d·A·|v_air|·v_air with A the projected body-box top area plus the four rotor
  # discs (0.0198 + 4·0.04104 = 0.184 m²): 0.92 N at 5 m/s airspeed.
  drag_coefficient: 0.325         # C_d [-] AirSim's linear drag coefficient [A]

simulation:
  physics_dt_s: 0.00125           # [s] MuJoCo step, 800 Hz: IMU 100/200/400 Hz and camera 20 Hz land on steps [D]
