"""The ``forehand`` console command: thin wrappers over library functions, imported lazily."""
