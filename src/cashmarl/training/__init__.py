"""cashmarl.training."""
