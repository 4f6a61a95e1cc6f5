# Impulse gust against the heading at 0.2 s of a level hover (paper Table 2, Fig. 3a).
name: impulse_10
duration_s: 5.0
wind: {kind: impulse, speed_m_s: 10, start_s: 0.2, duration_s: 0.1, direction: against_heading}
