"""cashmarl.tasks."""
