"""The dynamics twin: the MuJoCo twin predictor, its Kalman re-sync, the client for a twin in another
process, and the one twin loop (predict, fault flag, EKF step) every flight uses."""
