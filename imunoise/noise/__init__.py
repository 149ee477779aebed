"""Characterization: stochastic error models per axis (white, flicker, Gauss-Markov, random
walk, quantization, ramp), their closed-form AVAR/PSD, the IEEE Std 952 fits and the
discrete-time values a filter uses.
"""
