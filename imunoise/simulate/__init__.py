"""Simulation: IMU noise with known parameters, static recordings and vehicle drives.

Submodules
----------
noise
    Per-term noise generators (white, true flicker, Gauss-Markov, random walk, ramp,
    turn-on bias, quantizer) and the streaming multi-axis
    :class:`~imunoise.simulate.noise.NoiseGenerator`.
static
    :func:`~imunoise.simulate.static.simulate_static`: static six-axis recordings.
trajectory
    The tricycle test-trajectory generator (kinematic single-track vehicle, Rajamani 2012 §2.2)
    and its truth.
reference
    A high-order reference strapdown integrator used to verify the generator.
sensors, scenario, drive
    IMU, GNSS, wheel-speed and steering-angle readings of a drive; scenario TOML files.
vibration
    Engine and road vibration at the IMU (exact interval means of sinusoids).
"""
