# Gait-phase estimator (`ros2 run jlo_controller phase_estimator --ros-args --params-file FILE`).
# Loaded into jlo_controller.core.phase_estimator.PhaseEstimatorParams (validated; a test keeps this
# file equal to the dataclass defaults). The offline path (pulses.phase_source: estimate) uses them.
/**/phase_estimator:
  ros__parameters:
    event_phase: 0.621              # ASSUMPTION: gait phase of the push-off peak (min of Winter's Table A.4 profile)
    level_fraction: 0.3             # a minimum counts below min + 0.3 (max - min) of the previous stride
    initial_level_rad: -0.2         # level before one stride is seen (-11.5 deg)
    initial_stride_period_s: 1.0    # stride period before two push-offs
    min_stride_period_s: 0.4        # event intervals outside [min, max] are not strides
    max_stride_period_s: 2.5        # no push-off for this long: gait lost, NaN until the next
    average_strides: 3              # stride period = mean of the last 3 intervals
    refractory_fraction: 0.5        # no second push-off within half a stride
    correction: none                # none (timing) | template: follow the measured angle along the gait template (Winter; ASSUMPTION; only for a wearer who walks it)
    correction_gain: 0.05           # fraction of the template's phase error corrected per sample
    correction_max_step: 0.002      # largest correction per sample [cycles]
    correction_slope_reg: 0.25      # [rad/cycle]: the correction fades out where the angle hardly changes
    method: push_off                # push_off | adaptive_oscillator (core/adaptive_oscillator.py)
    ao_harmonics: 6                 # adaptive_oscillator: oscillators in the pool (ASSUMPTION)
    ao_phase_gain: 20.0             # adaptive_oscillator: nu_phi [1/s] (ASSUMPTION)
    ao_frequency_gain: 20.0         # adaptive_oscillator: nu_omega [1/s^2] (ASSUMPTION)
    ao_amplitude_gain: 1.0          # adaptive_oscillator: eta [1/s] (ASSUMPTION)
    ao_warmup_strides: 5.0          # adaptive_oscillator: NaN for the first 5 initial stride periods
