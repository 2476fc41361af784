"""Object reconstruction from a masked RGB-D observation: SAM 3D (GPU), classical, oracle backends."""
