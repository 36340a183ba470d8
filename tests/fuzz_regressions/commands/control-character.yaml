commands:
  - {log_time_s: 1.0, action: set_linkpoint}
