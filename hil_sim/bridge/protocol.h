// The lockstep protocol's codes (hil_sim/PROTOCOL.md), the one place they are written: the
// bridge includes this header, and scout_hil/protocol.py reads its #defines when it is imported.
// Every line a code: #define NAME value // meaning
#ifndef SCOUT_BRIDGE_PROTOCOL_H
#define SCOUT_BRIDGE_PROTOCOL_H

#define PROTO_VERSION 1          // HELLO.version
// message types: plant -> bridge
#define MSG_TICK 0x01
#define MSG_PEEK 0x02
#define MSG_QUIT 0x03
#define MSG_PACE 0x04
#define MSG_PLANT 0x05           // load the plant library and its plant_t: the bridge steps it
#define MSG_RUN 0x06             // up to n ticks, the plant stepped between them by the bridge
// message types: bridge -> plant
#define MSG_HELLO 0x81
#define MSG_TICK_REPLY 0x82
#define MSG_PEEK_REPLY 0x83
#define MSG_BYE 0x84
#define MSG_PLANT_REPLY 0x85
#define MSG_RUN_REPLY 0x86
#define MSG_ERROR 0x8F

#define N_SERVO 6                // 3 joints per arm, 2 arms: left j1..3, right j1..3
#define N_ADC 6                  // ADC0..5, one potentiometer each
#define MAX_TICK_CYCLES 16000000 // one simulated second at 16 MHz
#define MAX_PAYLOAD 65535        // u16 length field
#define TICK_HEAD_BYTES 22       // a TICK's fixed part: the rest of its payload is UART bytes
#define NO_RESET 0xFFFFFFFF      // TICK.reset_at: no reset this tick
#define TICK_REPLY_FIXED 124     // a TICK_REPLY without events or UART bytes
#define RUN_HEAD_BYTES 32        // a RUN's fixed part, before the plant's state
#define RUN_RECORD 1             // RUN.flags: a row per tick in the reply
#define RUN_UNTIL_FRAME 2        // RUN.flags: stop after a tick that ends a firmware MAVLink frame
#define PLANT_PATH_MAX 4096      // PLANT: a library path's length at most

// TICK_REPLY servo flags
#define SERVO_ATTACHED 1         // pulsing: the last pulse ended within the attach window
#define SERVO_PIN_HIGH 2         // a pulse is in progress
#define SERVO_TRUNCATED 4        // the last pulse was cut short by a reset
#define SERVO_EVER 8             // at least one complete pulse since the bridge started

// reset kinds as reported (TICK_REPLY reset events)
#define RESET_WATCHDOG 1
#define RESET_EXTERNAL 2
#define RESET_OTHER 3
#define RESET_BROWN_OUT 4
#define RESET_POWER_ON 5
#define RESET_PORT_OPEN 6

// resets a TICK can command (reset_at bits 24..31)
#define INJECT_PIN 0             // the RESET pin (MCUSR.EXTRF)
#define INJECT_WATCHDOG 1        // a watchdog time-out (WDRF)
#define INJECT_BROWN_OUT 2       // a brown-out (BORF)
#define INJECT_POWER_ON 3        // a power cycle of the MCU (PORF, SRAM lost)
#define INJECT_PORT_OPEN 4       // the port's DTR pulse (EXTRF)
#define INJECT_KINDS 5

#endif
