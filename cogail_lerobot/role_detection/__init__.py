"""alpha-2 (the paper's §III-D): train the role detector, assemble and evaluate the role-switching robot."""
