"""BMS emulator: runs zones of the simulated plant as a REST client of the DCoPilot service.

`scenario` parses scenario files, `client` speaks the service's REST contract (with retries), `emulator`
steps the plant and applies the service's setpoints, `report` writes the CSV/PNG/HTML report, `demo` runs
the whole closed-loop demo (service process, DCoPilot run, retraining baseline).
"""
