"""Many runs at once: the paper's sweep, its report, and the held-out generalisation tables."""
