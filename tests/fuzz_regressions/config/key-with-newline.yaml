"replay\nx": 1
