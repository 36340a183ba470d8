- {g_100000000.5*s_l 
inkpoint}
