"""The plants: each a `PlantModel` (core/protocol.py) found by id through core/registry.py.

valve_clutch       solenoid pressure-reducing valve + wet clutch (plant reference, seeds 000/001/003)
amt_actuator       AMT clutch actuator: pressure control valve + clutch cylinder (seed 004)
shift_hydraulics   stepped automatic transmission shift hydraulics, four clutches (seed 002)
"""
