"""Built-in benchmark tasks, one module per task; ``progport.tasks.registry`` imports them all on demand."""
