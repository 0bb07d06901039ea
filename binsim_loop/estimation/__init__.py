"""Estimating the source position: the square-root UKF (`ukf`) and its Gaussian mixture (`gmukf`)."""
