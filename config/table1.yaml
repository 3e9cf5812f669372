# Table I of Thant & Aye, in SI units, as a ROS 2 params file for the node gait_planner.
# Every other parameter keeps its default (docs/node.md, "Parameters").
gait_planner:
  ros__parameters:
    timing:
      double_support_s: 0.15    # T_d
      apex_time_s: 0.5          # T_m
      step_period_s: 0.9        # T_c
    foot:
      ankle_height_m: 0.07      # L_an
      heel_length_m: 0.08       # L_ab
      toe_length_m: 0.08        # L_af
      toe_off_angle_rad: 0.5    # q_b
      heel_strike_angle_rad: 0.5  # q_f
    swing:
      apex_x_m: 0.24            # L_ao
      apex_height_m: 0.12       # H_ao
    step:
      length_m: 0.25            # D_s
    hip:
      liftoff_offset_m: 0.10    # x_sd
      touchdown_offset_m: 0.11  # x_ed
      min_height_m: 0.62        # H_hmin
      max_height_m: 0.63        # H_hmax
