# pyvisa-sim description of a SCPI data-acquisition unit (DAQ970A / 34970A style, a multiplexer card
# in slot 1) on LAN (a raw SCPI socket, port 5025) and on GPIB, wired as tests/test_logger_scpi.py's
# three channels: 101 and 102 type T thermocouples, 103 a PT100. Commands answer nothing, as on
# such an instrument; anything not listed queues -113 "Undefined header" for SYST:ERR?. The scan
# reads channel 102 as the overload +9.9E+37: its thermocouple is open.
spec: "1.1"
devices:
  daq:
    eom:
      TCPIP SOCKET: {q: "\n", r: "\n"}
      GPIB INSTR: {q: "\n", r: "\n"}
    error:
      error_queue:
        - q: "SYST:ERR?"
          default: '+0,"No error"'
          command_error: '-113,"Undefined header"'
    dialogues:
      - {q: "*IDN?", r: "Keysight Technologies,DAQ970A,MY58004321,A.03.01-01.00-03.01-00.02-01.01"}
      - {q: "*CLS"}
      - {q: "CONF:TEMP TC,T,(@101:102)"}
      - {q: "CONF:TEMP FRTD,85,(@103)"}
      - {q: "TEMP:TRAN:TC:CHEC ON,(@101:102)"}
      - {q: "ROUT:SCAN (@101:103)"}
      - {q: "READ?", r: "+2.134500E+01,+9.900000E+37,+2.087000E+01"}
resources:
  TCPIP::127.0.0.1::5025::SOCKET:
    device: daq
  GPIB0::9::INSTR:
    device: daq
