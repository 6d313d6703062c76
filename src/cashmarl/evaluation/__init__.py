"""cashmarl.evaluation."""
