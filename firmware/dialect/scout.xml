<?xml version="1.0"?>
<!-- Scout MAVLink dialect: the firmware <-> host messages; the one source of both ends' code.
     Messages use the block 54000..54099 (unallocated: pymavlink 2.4.50's all.xml names 52100+
     as the next free range and allocates nothing between 52100 and 60000; 54000 keeps clear
     of ranges allocated after it, e.g. 52500..52599).
     common.xml is included for the PARAM_* messages (the PARAM protocol); it includes
     standard.xml, which includes minimal.xml (HEARTBEAT).
     Protocol, sequences, timeouts and units: firmware/PROTOCOL.md. -->
<mavlink>
  <include>common.xml</include>
  <version>1</version>
  <dialect>54</dialect>
  <enums>
    <enum name="SCOUT_STATE">
      <description>Run state of the Scout firmware (also HEARTBEAT.custom_mode).</description>
      <entry value="0" name="SCOUT_STATE_BOOT"><description>Reset just happened; waiting for the first potentiometer readings. Servos detached.</description></entry>
      <entry value="1" name="SCOUT_STATE_DETACHED"><description>No servo pulses (servos limp). Leave with ATTACH or START.</description></entry>
      <entry value="2" name="SCOUT_STATE_IDLE"><description>Servos attached and holding their last commanded pulse; no run.</description></entry>
      <entry value="3" name="SCOUT_STATE_RUNNING"><description>Tracking the loaded trajectory; the control law runs every control period.</description></entry>
      <entry value="4" name="SCOUT_STATE_HOLD"><description>Run paused (HOLD command or host link lost): pulses frozen; RESUME continues, STOP ends the run.</description></entry>
      <entry value="5" name="SCOUT_STATE_DONE"><description>The trajectory's last waypoint time has passed; servos finish their ramps to the last targets and hold.</description></entry>
    </enum>
    <enum name="SCOUT_FLAGS" bitmask="true">
      <description>Status flags (telemetry and status).</description>
      <entry value="1" name="SCOUT_FLAG_ATTACHED"><description>Servo pulses are on.</description></entry>
      <entry value="2" name="SCOUT_FLAG_TRAJ_LOADED"><description>A complete trajectory is loaded.</description></entry>
      <entry value="4" name="SCOUT_FLAG_UPLOAD_ACTIVE"><description>A trajectory upload is in progress.</description></entry>
      <entry value="8" name="SCOUT_FLAG_LINK_LOST"><description>No host HEARTBEAT within HB_TIMEOUT_MS.</description></entry>
      <entry value="16" name="SCOUT_FLAG_HOLD_LINK"><description>The current HOLD was caused by host link loss.</description></entry>
      <entry value="32" name="SCOUT_FLAG_CLAMPED"><description>A servo target was clamped to a soft joint limit in the last control update.</description></entry>
      <entry value="64" name="SCOUT_FLAG_OVERRUN"><description>At least one control period was missed since boot (or RESET_STATS).</description></entry>
      <entry value="128" name="SCOUT_FLAG_PARAM_DEFAULTS"><description>EEPROM parameters were invalid at boot; defaults in use (see SCOUT_STATUS.param_status).</description></entry>
      <entry value="256" name="SCOUT_FLAG_EEPROM_BUSY"><description>Parameters are being written to EEPROM.</description></entry>
      <entry value="512" name="SCOUT_FLAG_WARM_RESUME"><description>After a warm reset the servos resumed at their pre-reset pulses.</description></entry>
      <entry value="1024" name="SCOUT_FLAG_SPEED_SAT"><description>A speed command was 255 (torque at or above U_LIMIT) in the last control update.</description></entry>
      <entry value="2048" name="SCOUT_FLAG_ADC_STALE"><description>No new potentiometer sample arrived for the last control update.</description></entry>
      <entry value="4096" name="SCOUT_FLAG_STREAMING"><description>The loaded trajectory is a stream (SCOUT_STREAM_OPEN): a bounded queue the host keeps filled.</description></entry>
      <entry value="8192" name="SCOUT_FLAG_STREAM_DRY"><description>The stream's queue ran dry: the trajectory clock stands at its last point, which is held at rest, until the next point arrives (the motion then continues from there, later by the time spent dry).</description></entry>
    </enum>
    <enum name="SCOUT_RESET_CAUSE" bitmask="true">
      <description>Why the firmware started (SCOUT_STATUS.reset_cause). Bits 1..16 are MCUSR's as the chip records them. With SCOUT_RESET_BOOTLOADER the stock bootloader ran first and cleared MCUSR, and the other bits are inferred (firmware/src/core/reset.c): WATCHDOG exactly (the bootloader's own jump after a watchdog reset), POWER_ON from RAM lost, EXTERNAL and BROWN_OUT together for "one of them" (RAM kept: the reset pin, the port's DTR auto-reset, or a brown-out).</description>
      <entry value="1" name="SCOUT_RESET_POWER_ON"><description>Power-on (MCUSR.PORF).</description></entry>
      <entry value="2" name="SCOUT_RESET_EXTERNAL"><description>The RESET pin, which the Mega's USB chip pulls when a program opens the port (MCUSR.EXTRF).</description></entry>
      <entry value="4" name="SCOUT_RESET_BROWN_OUT"><description>Supply below the brown-out level, 2.7 V as shipped (MCUSR.BORF).</description></entry>
      <entry value="8" name="SCOUT_RESET_WATCHDOG"><description>Watchdog time-out, the firmware's own REBOOT included (MCUSR.WDRF).</description></entry>
      <entry value="16" name="SCOUT_RESET_JTAG"><description>JTAG reset (MCUSR.JTRF).</description></entry>
      <entry value="32" name="SCOUT_RESET_BOOTLOADER"><description>The stock bootloader ran before the firmware and cleared MCUSR; the other bits are inferred.</description></entry>
      <entry value="64" name="SCOUT_RESET_NO_RESET"><description>The firmware restarted at address 0 without a reset (a jump, e.g. a corrupted return address).</description></entry>
    </enum>
    <enum name="SCOUT_TRAJ_RESULT">
      <description>Result of a trajectory upload (SCOUT_TRAJ_ACK.result).</description>
      <entry value="0" name="SCOUT_TRAJ_ACCEPTED"><description>All items received and valid; the trajectory replaced the loaded one.</description></entry>
      <entry value="1" name="SCOUT_TRAJ_ERR_COUNT"><description>count is 0 or above SCOUT_STATUS.traj_capacity.</description></entry>
      <entry value="2" name="SCOUT_TRAJ_ERR_BUSY"><description>Refused: the firmware is RUNNING.</description></entry>
      <entry value="3" name="SCOUT_TRAJ_ERR_TIME_ORDER"><description>Item time not strictly greater than the previous item's (seq names the item).</description></entry>
      <entry value="4" name="SCOUT_TRAJ_ERR_JOINT_LIMIT"><description>Item target outside the joint's soft limits [Q_MIN, Q_MAX] (seq and joint name it).</description></entry>
      <entry value="5" name="SCOUT_TRAJ_ERR_FF_SCALE"><description>ff_scale negative, not finite or above 1 N m per count, or an item has non-zero ff with ff_scale 0.</description></entry>
      <entry value="6" name="SCOUT_TRAJ_ERR_TIMEOUT"><description>The requested item did not arrive after all retries; upload abandoned.</description></entry>
      <entry value="7" name="SCOUT_TRAJ_ERR_CANCELLED"><description>A COUNT with another traj_id replaced this upload.</description></entry>
      <entry value="8" name="SCOUT_TRAJ_ERR_NO_UPLOAD"><description>An item arrived for a traj_id that has no upload in progress and is not the last finished upload's (whose final ACK is repeated instead).</description></entry>
      <entry value="9" name="SCOUT_TRAJ_ERR_AUTH"><description>A signing key is provisioned and this COUNT or ITEM was unsigned or its signature did not match; nothing was changed (replays are dropped silently).</description></entry>
    </enum>
    <enum name="SCOUT_STREAM_RESULT">
      <description>Result of a stream message (SCOUT_STREAM_ACK.result).</description>
      <entry value="0" name="SCOUT_STREAM_ACCEPTED"><description>Taken (or a duplicate of one taken: seq says what comes next); also the firmware's own reports when points were consumed or the queue ran dry.</description></entry>
      <entry value="1" name="SCOUT_STREAM_ERR_BUSY"><description>OPEN refused: the firmware is RUNNING, or a trajectory upload is in progress.</description></entry>
      <entry value="2" name="SCOUT_STREAM_ERR_FF_SCALE"><description>OPEN: ff_scale negative, not finite or above 1 N m per count; ITEM: non-zero ff with ff_scale 0.</description></entry>
      <entry value="3" name="SCOUT_STREAM_ERR_NO_STREAM"><description>ITEM for a stream_id that is not the open stream (none open, another one, or it was ended by STOP or an upload).</description></entry>
      <entry value="4" name="SCOUT_STREAM_ERR_SEQ"><description>ITEM ahead of the next expected one (an item was lost): send again from seq.</description></entry>
      <entry value="5" name="SCOUT_STREAM_ERR_FULL"><description>No room: the queue is full, or the point lies beyond its 65.535 s time window; send it again after the next ACK frees room.</description></entry>
      <entry value="6" name="SCOUT_STREAM_ERR_TIME_ORDER"><description>The point's time is not after the previous point's (seq names it).</description></entry>
      <entry value="7" name="SCOUT_STREAM_ERR_JOINT_LIMIT"><description>The point's target is outside a joint's soft limits [Q_MIN, Q_MAX] (seq and joint name it); it was not queued.</description></entry>
      <entry value="8" name="SCOUT_STREAM_ERR_ENDED"><description>ITEM after the point flagged last: the stream takes no more.</description></entry>
      <entry value="9" name="SCOUT_STREAM_ERR_AUTH"><description>A signing key is provisioned and this OPEN or ITEM was unsigned or wrongly signed; nothing changed.</description></entry>
    </enum>
    <enum name="SCOUT_STREAM_ITEM_FLAGS" bitmask="true">
      <description>SCOUT_STREAM_ITEM.flags.</description>
      <entry value="1" name="SCOUT_STREAM_ITEM_LAST"><description>The stream's last point: when the trajectory clock reaches it the run is DONE (instead of running dry).</description></entry>
    </enum>
    <enum name="SCOUT_CMD">
      <description>Commands (SCOUT_COMMAND.command).</description>
      <entry value="1" name="SCOUT_CMD_START"><description>Start the loaded trajectory at t = 0 (from DETACHED, IDLE, HOLD, DONE). Attaches the servos at their measured angles if detached.</description></entry>
      <entry value="2" name="SCOUT_CMD_STOP"><description>End the run; servos hold their current pulses (state IDLE).</description></entry>
      <entry value="3" name="SCOUT_CMD_HOLD"><description>Pause the run (RUNNING -> HOLD); from DETACHED it attaches at the measured angles (-> IDLE).</description></entry>
      <entry value="4" name="SCOUT_CMD_RESUME"><description>Continue a paused run where it stopped (HOLD -> RUNNING).</description></entry>
      <entry value="5" name="SCOUT_CMD_ATTACH"><description>Start pulses at the measured angles (DETACHED -> IDLE).</description></entry>
      <entry value="6" name="SCOUT_CMD_DETACH"><description>Stop all pulses (not while RUNNING).</description></entry>
      <entry value="7" name="SCOUT_CMD_PARAM_RESET"><description>Reset every parameter to its default and save (not while RUNNING).</description></entry>
      <entry value="8" name="SCOUT_CMD_RESET_STATS"><description>Zero the counters and the cycle maximum.</description></entry>
      <entry value="9" name="SCOUT_CMD_REBOOT"><description>Reset the MCU through the watchdog (not while RUNNING); the ACK is sent first.</description></entry>
    </enum>
    <enum name="SCOUT_CMD_RESULT">
      <description>Result of a command (SCOUT_COMMAND_ACK.result).</description>
      <entry value="0" name="SCOUT_CMD_ACCEPTED"><description>Done.</description></entry>
      <entry value="1" name="SCOUT_CMD_ERR_STATE"><description>Not allowed in the current state.</description></entry>
      <entry value="2" name="SCOUT_CMD_ERR_NO_TRAJ"><description>START without a loaded trajectory.</description></entry>
      <entry value="3" name="SCOUT_CMD_ERR_TRAJ_ID"><description>START's traj_id is not the loaded trajectory's.</description></entry>
      <entry value="4" name="SCOUT_CMD_ERR_UNKNOWN"><description>Unknown command.</description></entry>
      <entry value="5" name="SCOUT_CMD_ERR_LINK"><description>START or RESUME without a host HEARTBEAT within HB_TIMEOUT_MS.</description></entry>
      <entry value="6" name="SCOUT_CMD_ERR_BUSY"><description>A trajectory upload is in progress.</description></entry>
      <entry value="7" name="SCOUT_CMD_ERR_FAR"><description>START: a measured joint is further than START_TOL_RAD from waypoint 0 (bring the arm there first, e.g. with a slow trajectory that starts where it is).</description></entry>
      <entry value="8" name="SCOUT_CMD_ERR_AUTH"><description>A signing key is provisioned and the command was unsigned or its signature did not match; nothing was done (replays are dropped silently).</description></entry>
    </enum>
    <enum name="SCOUT_SIGNING">
      <description>MAVLink 2 signing state of the firmware (SCOUT_STATUS.signing).</description>
      <entry value="0" name="SCOUT_SIGNING_OFF"><description>No key provisioned: every frame is taken, signed or not.</description></entry>
      <entry value="1" name="SCOUT_SIGNING_ON"><description>A key is provisioned: HEARTBEAT, SCOUT_COMMAND, SCOUT_TRAJ_COUNT / ITEM, PARAM_SET and SETUP_SIGNING are taken only with a valid signature and a fresh timestamp.</description></entry>
      <entry value="2" name="SCOUT_SIGNING_BROKEN"><description>A key record exists in EEPROM but neither copy reads back: the protected messages are refused (fail closed) until the EEPROM key records are erased.</description></entry>
    </enum>
    <enum name="SCOUT_PARAM_STATUS">
      <description>What the firmware found in EEPROM at boot (SCOUT_STATUS.param_status).</description>
      <entry value="0" name="SCOUT_PARAM_LOADED"><description>Valid record loaded.</description></entry>
      <entry value="1" name="SCOUT_PARAM_BLANK"><description>No record (erased EEPROM); defaults.</description></entry>
      <entry value="2" name="SCOUT_PARAM_BAD_VERSION"><description>Record of another layout version; defaults.</description></entry>
      <entry value="3" name="SCOUT_PARAM_BAD_CRC"><description>Record checksum wrong; defaults.</description></entry>
      <entry value="4" name="SCOUT_PARAM_BAD_VALUE"><description>Record valid but a value out of range; defaults.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="54000" name="SCOUT_TRAJ_COUNT">
      <description>Host -> firmware: start a trajectory upload of count items (mission-protocol style). Answered by SCOUT_TRAJ_REQUEST seq 0, or SCOUT_TRAJ_ACK with an error.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="traj_id">Host-chosen trajectory id (echoed in every upload message and in START).</field>
      <field type="uint16_t" name="count">Number of items (1..traj_capacity).</field>
      <field type="float" name="ff_scale">Feed-forward torque per count of SCOUT_TRAJ_ITEM.ff [N m]; 0 = no feed-forward.</field>
    </message>
    <message id="54001" name="SCOUT_TRAJ_REQUEST">
      <description>Firmware -> host: send item seq of upload traj_id.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the upload.</field>
      <field type="uint16_t" name="seq">Requested item index (0..count-1).</field>
    </message>
    <message id="54002" name="SCOUT_TRAJ_ITEM">
      <description>Host -> firmware: one waypoint; only the requested seq is taken.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the upload.</field>
      <field type="uint16_t" name="seq">Item index.</field>
      <field type="uint16_t" name="t_ms" units="ms">Waypoint time from START; strictly increasing with seq.</field>
      <field type="int16_t[6]" name="q">Joint targets, order L1 L2 L3 R1 R2 R3 [1e-4 rad] (model joint angles).</field>
      <field type="int8_t[6]" name="ff">Feed-forward torques, same order [ff_scale N m per count].</field>
    </message>
    <message id="54003" name="SCOUT_TRAJ_ACK">
      <description>Firmware -> host: end of an upload (accepted or why not).</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the upload.</field>
      <field type="uint8_t" name="result" enum="SCOUT_TRAJ_RESULT">Result.</field>
      <field type="uint16_t" name="seq">ACCEPTED: count. Item errors: the item. TIMEOUT / CANCELLED: the item awaited. ERR_COUNT: the count asked. Else 0 (NO_UPLOAD: the item received).</field>
      <field type="uint8_t" name="joint">Offending joint 0..5 (L1..R3) for JOINT_LIMIT, else 255.</field>
      <field type="uint16_t" name="crc">When accepted: CRC-16/MCRF4XX (MAVLink X.25) over the stored items, see PROTOCOL.md; else 0.</field>
    </message>
    <message id="54004" name="SCOUT_COMMAND">
      <description>Host -> firmware: a run command; always answered by SCOUT_COMMAND_ACK.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint8_t" name="command" enum="SCOUT_CMD">Command.</field>
      <field type="uint16_t" name="nonce">Host-chosen number echoed in the ACK (match retries).</field>
      <field type="uint16_t" name="traj_id">START: id of the loaded trajectory to run; ignored otherwise.</field>
    </message>
    <message id="54005" name="SCOUT_COMMAND_ACK">
      <description>Firmware -> host: outcome of a SCOUT_COMMAND.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint8_t" name="command" enum="SCOUT_CMD">Command answered.</field>
      <field type="uint16_t" name="nonce">Echo of the command's nonce.</field>
      <field type="uint8_t" name="result" enum="SCOUT_CMD_RESULT">Result.</field>
      <field type="uint8_t" name="state" enum="SCOUT_STATE">State after the command.</field>
    </message>
    <message id="54006" name="SCOUT_TELEMETRY">
      <description>Firmware -> host: one control update's values, at TELEM_RATE_HZ (sent right after the update it describes). Joint order L1 L2 L3 R1 R2 R3.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Time of the update since boot.</field>
      <field type="uint32_t" name="traj_time_ms" units="ms">Trajectory time of the update (0 when no run).</field>
      <field type="uint32_t" name="cycles">CPU cycles of this control update (marker PA0 span).</field>
      <field type="uint16_t" name="flags" enum="SCOUT_FLAGS" display="bitmask">Status flags.</field>
      <field type="uint8_t" name="state" enum="SCOUT_STATE">State.</field>
      <field type="uint8_t" name="wp_index">Index of the trajectory segment's start waypoint.</field>
      <field type="int16_t[6]" name="q">Measured joint angles [1e-4 rad].</field>
      <field type="int16_t[6]" name="qd">Estimated joint velocities [1e-3 rad/s].</field>
      <field type="int16_t[6]" name="q_des">Desired joint angles (interpolated) [1e-4 rad].</field>
      <field type="int16_t[6]" name="u">Torque command: law + feed-forward [1e-3 N m], saturated to int16.</field>
      <field type="uint16_t[6]" name="pulse">Pulse sent this frame [0.5 us ticks].</field>
      <field type="uint16_t[6]" name="pulse_target">Servo target pulse [0.5 us ticks].</field>
      <field type="uint8_t[6]" name="speed">VarSpeedServo speed command (1..255; 0 = jump).</field>
    </message>
    <message id="54007" name="SCOUT_STATUS">
      <description>Firmware -> host: health and counters, 1 Hz (after each HEARTBEAT).</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Time since boot.</field>
      <field type="uint8_t" name="state" enum="SCOUT_STATE">State.</field>
      <field type="uint16_t" name="flags" enum="SCOUT_FLAGS" display="bitmask">Status flags.</field>
      <field type="uint8_t" name="reset_cause" enum="SCOUT_RESET_CAUSE" display="bitmask">Why the firmware started (bits may combine).</field>
      <field type="uint8_t" name="param_status" enum="SCOUT_PARAM_STATUS">EEPROM parameter record status at boot.</field>
      <field type="uint16_t" name="traj_id">Loaded trajectory id (valid with SCOUT_FLAG_TRAJ_LOADED).</field>
      <field type="uint16_t" name="traj_count">Items in the loaded trajectory.</field>
      <field type="uint16_t" name="traj_capacity">Maximum items per trajectory.</field>
      <field type="uint16_t" name="period_ms" units="ms">Control period in use.</field>
      <field type="uint32_t" name="cycles_max">Largest control-update cost since boot or RESET_STATS [cycles].</field>
      <field type="uint32_t" name="updates">Control updates since boot.</field>
      <field type="uint16_t" name="overruns">Control periods missed (update started late by a period or more).</field>
      <field type="uint16_t" name="rx_bad">Frames dropped: bad CRC, unknown message id, or parser errors.</field>
      <field type="uint16_t" name="rx_ignored">Valid frames not handled (other target, unsupported message).</field>
      <field type="uint16_t" name="rx_overflow">Bytes lost to a full UART receive buffer.</field>
      <field type="uint16_t" name="tx_dropped">Outgoing messages dropped for a full transmit buffer.</field>
      <field type="uint16_t" name="link_losses">Host heartbeat timeouts during a run.</field>
      <field type="uint16_t" name="stack_free" units="bytes">Stack bytes never used since boot (painted-stack high-water mark).</field>
      <field type="uint16_t" name="ram_static" units="bytes">Static RAM (.data + .bss + .noinit).</field>
      <field type="char[8]" name="law">Name of the compiled control law (SCOUT_LAW_NAME).</field>
      <extensions/>
      <field type="uint8_t" name="signing" enum="SCOUT_SIGNING">MAVLink 2 signing state.</field>
      <field type="uint16_t" name="rx_unsigned">Protected frames refused because unsigned while a key is provisioned.</field>
      <field type="uint16_t" name="rx_bad_sig">Protected frames refused because their signature did not match the key.</field>
      <field type="uint16_t" name="rx_replay">Signed frames dropped because their timestamp was not newer than allowed (replays, link duplicates).</field>
      <field type="uint32_t" name="sig_cycles">CPU cycles of the last signature check (SHA-256 and timestamp rules).</field>
      <field type="uint64_t" name="sign_timestamp">Highest signing timestamp accepted [10 us since 2015-01-01]; a host must sign with later ones.</field>
    </message>
    <message id="54008" name="SCOUT_STREAM_OPEN">
      <description>Host -> firmware: replace the loaded trajectory by an empty stream, a bounded queue of points (traj_capacity) that the host keeps filled with SCOUT_STREAM_ITEM while it runs. Answered by SCOUT_STREAM_ACK; a repeated OPEN (same stream_id and ff_scale, not started) only repeats the ACK. START names stream_id.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="stream_id">Host-chosen id (in every item, ACK and in START).</field>
      <field type="float" name="ff_scale">Feed-forward torque per count of SCOUT_STREAM_ITEM.ff [N m]; 0 = no feed-forward.</field>
    </message>
    <message id="54009" name="SCOUT_STREAM_ITEM">
      <description>Host -> firmware: the stream's next point; taken only when seq is the next expected one and the queue has room (SCOUT_STREAM_ACK.free). Always answered by SCOUT_STREAM_ACK.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="stream_id">Id of the open stream.</field>
      <field type="uint16_t" name="seq">Point index, counting from 0 and wrapping at 65536.</field>
      <field type="uint32_t" name="t_ms" units="ms">Point time from START; strictly increasing.</field>
      <field type="int16_t[6]" name="q">Joint targets, order L1 L2 L3 R1 R2 R3 [1e-4 rad].</field>
      <field type="int8_t[6]" name="ff">Feed-forward torques, same order [ff_scale N m per count].</field>
      <field type="uint8_t" name="flags" enum="SCOUT_STREAM_ITEM_FLAGS" display="bitmask">SCOUT_STREAM_ITEM_LAST on the final point.</field>
    </message>
    <message id="54010" name="SCOUT_STREAM_ACK">
      <description>Firmware -> host: the stream's queue: the answer to every OPEN and ITEM, and sent unasked when points are consumed (room freed) or the queue runs dry. The host may send items seq .. seq + free - 1.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="stream_id">Id of the stream.</field>
      <field type="uint8_t" name="result" enum="SCOUT_STREAM_RESULT">Result.</field>
      <field type="uint16_t" name="seq">The next item expected (all before it are queued or done); for TIME_ORDER / JOINT_LIMIT the refused item.</field>
      <field type="uint8_t" name="free">Queue slots free.</field>
      <field type="uint8_t" name="depth">Points in the queue from the current segment's start on.</field>
      <field type="uint16_t" name="underruns">Times the queue ran dry during this stream (SCOUT_FLAG_STREAM_DRY).</field>
      <field type="uint8_t" name="joint">Offending joint 0..5 (L1..R3) for JOINT_LIMIT, else 255.</field>
    </message>
  </messages>
</mavlink>
