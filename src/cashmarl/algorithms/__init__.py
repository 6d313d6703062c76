"""cashmarl.algorithms."""
