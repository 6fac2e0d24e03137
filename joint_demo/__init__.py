"""MuJoCo humanoid-leg co-simulation (see issue: leg model and master)."""
