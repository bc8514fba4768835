"""wtkit: autonomous UAV inspection of wind turbines.

Synthetic data from a pybullet scene, a clean-room YOLOv5 detector, mAP evaluation and a DQN
inspection policy that observes the detector's output. Importing wtkit is cheap: no network,
no threads configured, no heavy imports.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
