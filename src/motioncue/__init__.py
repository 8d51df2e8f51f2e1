"""motioncue: flight-simulator motion cueing for a 6-6 Stewart platform.

JSBSim flight dynamics -> washout filter -> inverse kinematics and workspace
clamping -> eigenstructure tracking controller -> platform (simulated or real).
Every stage is a transport-free object with ``step()`` / ``reset()``.
"""

__version__ = "0.1.0"
