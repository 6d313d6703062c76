"""cashmarl.networks."""
