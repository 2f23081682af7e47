"""What a user runs on one policy: training, evaluation, sim-to-grid transfer and rendering to video."""
