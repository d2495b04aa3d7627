"""People in the loop: two people record demonstrations, one person plays with a trained robot."""
