"""Planning: where the arm can harvest (reach), scan poses, grasp orientation and plans, and
the staged and straight joint trajectories."""
