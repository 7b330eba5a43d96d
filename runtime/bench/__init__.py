"""Speed: the benchmark of the closed loop and the bare C loop it is measured against."""
