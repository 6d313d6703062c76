"""cashmarl.experiments."""
