"""softleg control: leg model, Eigenmanifold, estimation, controller, recording and analysis."""
