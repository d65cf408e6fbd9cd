"""The simulator kernel's array layout: the parameter vector (`P_*`, filled by `plant.scene.Scene.params`),
the per-scene state (`S_*`), the physical action (`A_*`) and the per-step outputs (`OUT_NAMES`, `O_*`).

Plain integer constants with no imports, so the scene, the assets, the kernel (`plant.physics`) and the
simulator (`plant.core`) all read one layout without importing each other; numba reads these module-level
ints as compile-time constants.
"""

from __future__ import annotations

# --- parameter vector layout ------------------------------------------------------------------------------
P_C_AIR = 0  # kJ/K, room air node heat capacity
P_M_AIR = 1  # kg, room dry-air mass (moisture node)
P_C_MASS = 2  # kJ/K, equipment/structure node
P_K_MASS = 3  # kW/K, mass <-> air conductance
P_F_AIR = 4  # 1, fraction of IT heat straight into air
P_UA = 5  # kW/K, envelope
P_M_OA = 6  # kg/s, outdoor air (infiltration/ventilation)
P_IDLE = 7  # kW per server
P_PEAK = 8  # kW per server
P_M_CRAC = 9  # kg/s, design airflow
P_FAN = 10  # kW at design airflow
P_FMIN = 11  # 1
P_CF_MAX = 12  # 1
P_ADP = 13  # K
P_HAS_DH = 14  # 0/1
P_DH_M = 15  # kg/s
P_DH_CF = 16
P_DH_TEVAP = 17  # C
P_DH_POWER = 18  # kW
P_HUM_CAP = 19  # kg/s
P_HUM_POWER = 20  # kW
P_CHW_RESET = 21  # K
P_CH_CAP = 22  # kW
P_CH_ETA = 23
P_CH_EVAP_APP = 24  # K
P_CH_COND_APP = 25  # K
P_CH_PLC = 26
P_CH_MIN_LIFT = 27  # K
P_CHW_MIN = 28  # C
P_CHW_MAX = 29  # C
P_CHWP_FLOW = 30  # kg/s
P_CHWP_POWER = 31  # kW
P_CHWP_FMIN = 32
P_CWP_FLOW = 33  # kg/s
P_CWP_POWER = 34  # kW
P_TW_AIR = 35  # kg/s
P_TW_FAN = 36  # kW
P_TW_NTU = 37
P_TW_NEXP = 38
P_TW_NAT = 39
P_TW_DRIFT = 40
P_TW_COC = 41
P_TW_DEFAULT = 42
# IT power model beyond the linear idle-to-peak curve (0 = off, the nominal scenes)
P_IT_SENS = 43  # 1/K, server power rise per K of server inlet above the reference (leakage)
P_IT_TREF = 44  # C, inlet temperature above which leakage power rises
P_SFAN_POWER = 45  # kW per server, server fans at full speed (0 = fans not modelled)
P_SFAN_MIN = 46  # 1, server fan minimum speed
P_SFAN_T0 = 47  # C, inlet temperature where the fans leave their minimum speed
P_SFAN_RAMP = 48  # 1/K, fan speed increase per K of inlet above P_SFAN_T0
# real-site realism (defaults reproduce the nominal scenes bit for bit)
P_RECIRC = 49  # 1, server inlet = supply + r (zone - supply); 1 = open room (servers breathe zone air)
P_COIL_CAP = 50  # kW, sensible capacity limit of the coil (0 = unlimited)
P_SUBDIV = 51  # sub-step divisor: each sub-step is split into this many (light rooms)
P_LOOP_ON = 52  # 0 direct (airflow is an action), 1 supervisory (the site's local fan PI owns the airflow)
P_LOOP_CV = 53  # 0: the loop reads zone air, 1: rack inlet
P_LOOP_KP = 54  # 1/K, airflow fraction per K of error
P_LOOP_TI = 55  # s, integral time
P_LOOP_UMIN = 56  # 1, minimum airflow fraction the loop commands
P_LOOP_UMAX = 57  # 1, maximum airflow fraction the loop commands
N_PARAMS = 58

# --- state layout -----------------------------------------------------------------------------------------
S_TA = 0  # room air temperature
S_TM = 1  # equipment/structure temperature
S_W = 2  # room humidity ratio
S_TCW = 3  # condenser water leaving tower (warm start of the plant loop)
S_LOOP_I = 4  # the local loop's integral term (airflow fraction), supervisory zones
N_STATE = 5

# --- action layout (physical) -----------------------------------------------------------------------------
A_TSA = 0
A_FLOW = 1
A_DH = 2
A_CHW = 3
A_TOWER = 4
A_LOOP_SP = 5  # C, the local loop's temperature setpoint (supervisory zones)
N_ACT = 6

# --- per-step outputs -------------------------------------------------------------------------------------
OUT_NAMES = (
    "zone_air_temperature",
    "zone_relative_humidity",
    "supply_air_temperature",
    "it_power",
    "crac_fan_power",
    "chiller_power",
    "chw_pump_power",
    "cw_pump_power",
    "tower_fan_power",
    "dehumidifier_power",
    "coil_load",
    "heat_rejected",
    "chilled_water_temperature",
    "condenser_water_temperature",
    "evaporation",
    "drift",
    "blowdown",
    "it_energy",
    # room energy-balance terms over the step (kJ): stored heat change and net inflow
    "room_stored_heat",
    "room_heat_in",
    "supply_heat_removed",
    "envelope_heat_in",
    "outdoor_dry_bulb",
    "outdoor_wet_bulb",
    "outdoor_relative_humidity",
    "mass_temperature",
    "server_fan_power",  # the server fans' share of it_power
    "rack_inlet_temperature",  # server inlet at the step end: supply + r (zone - supply); zone air if r = 1
    "achieved_airflow_fraction",  # the CRAC fan's airflow fraction, mean over the step (commanded or loop)
)
OUT = {n: i for i, n in enumerate(OUT_NAMES)}
N_OUT = len(OUT_NAMES)
# index constants for the kernel (numba reads module-level ints as compile-time constants)
O_TA = OUT["zone_air_temperature"]
O_RH = OUT["zone_relative_humidity"]
O_TSA = OUT["supply_air_temperature"]
O_IT = OUT["it_power"]
O_FAN = OUT["crac_fan_power"]
O_CH = OUT["chiller_power"]
O_CHWP = OUT["chw_pump_power"]
O_CWP = OUT["cw_pump_power"]
O_TF = OUT["tower_fan_power"]
O_DH = OUT["dehumidifier_power"]
O_COIL = OUT["coil_load"]
O_REJ = OUT["heat_rejected"]
O_TCHW = OUT["chilled_water_temperature"]
O_TCW = OUT["condenser_water_temperature"]
O_EVAP = OUT["evaporation"]
O_DRIFT = OUT["drift"]
O_BLOW = OUT["blowdown"]
O_IT_E = OUT["it_energy"]
O_STORED = OUT["room_stored_heat"]
O_HEAT_IN = OUT["room_heat_in"]
O_SUP_REM = OUT["supply_heat_removed"]
O_ENV_IN = OUT["envelope_heat_in"]
O_DB = OUT["outdoor_dry_bulb"]
O_WB = OUT["outdoor_wet_bulb"]
O_ORH = OUT["outdoor_relative_humidity"]
O_TM = OUT["mass_temperature"]
O_SFAN = OUT["server_fan_power"]
O_INLET = OUT["rack_inlet_temperature"]
O_FLOW = OUT["achieved_airflow_fraction"]
