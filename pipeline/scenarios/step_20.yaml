# Step gust along the heading from 0.2 s for 0.3 s of a level hover (paper Table 2, Fig. 3b).
name: step_20
duration_s: 5.0
wind: {kind: step, speed_m_s: 20, start_s: 0.2, duration_s: 0.3, direction: along_heading}
