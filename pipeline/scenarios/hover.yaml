# Level hover from rest: the 0° cell of the learned-parameter table (paper Table 3).
name: hover
duration_s: 5.0
