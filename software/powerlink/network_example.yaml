# POWERLINK network for the project's MN and two firmware CNs (tests/powerlink/test_pdo.py
# configures CN 1 with exactly these entries). Write the MN's concise configuration with
#   .venv/bin/python -m software.powerlink.cdc software/powerlink/network_example.yaml -o mnobd.cdc --dump
cycle_us: 5000
conf_date: 15330          # days since 1984-01-01: 0x1020/1 of each CN, the MN's 0x1F26/<node>
conf_time: 43200000       # ms after midnight: 0x1020/2, the MN's 0x1F27/<node>
nodes:
  1:
    # 4 motors out of a 36-byte PReq: motors 2, 5, 7 where the default layout has them
    # (5 bytes per motor: setpoint i32, mode u8), motor 12 from motor 1's bytes, its mode
    # from byte 35
    rpdo:
      - {object: 0x6000/12, offset: 0}
      - {object: 0x6001/12, offset: 35}
      - {object: 0x6000/2, offset: 5}
      - {object: 0x6001/2}
      - {object: 0x6000/5, offset: 20}
      - {object: 0x6001/5}
      - {object: 0x6000/7, offset: 30}
      - {object: 0x6001/7}
    # a 36-byte PRes: motors 12, 5, 2 (position, velocity, displacement, current, status)
    tpdo:
      - {object: 0x6100/12}
      - {object: 0x6101/12}
      - {object: 0x6102/12}
      - {object: 0x6103/12}
      - {object: 0x6104/12}
      - {object: 0x6100/5}
      - {object: 0x6101/5}
      - {object: 0x6102/5}
      - {object: 0x6103/5}
      - {object: 0x6104/5}
      - {object: 0x6100/2}
      - {object: 0x6101/2}
      - {object: 0x6102/2}
      - {object: 0x6103/2}
      - {object: 0x6104/2}
    pres_timeout_ns: 1000000
  2:
    rpdo: default
    tpdo: default
