"""MDT (Reuss et al., RSS 2024): multimodal diffusion transformer with MGF and CLA auxiliary losses."""
