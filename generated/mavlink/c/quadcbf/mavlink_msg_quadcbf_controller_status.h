#pragma once
// MESSAGE QUADCBF_CONTROLLER_STATUS PACKING

#include <stdint.h>

#define MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS 44001


typedef struct __mavlink_quadcbf_controller_status_t {
 uint64_t time_usec; /*< [us] Time of the step (simulation clock).*/
 float decision_time_us; /*< [us] Wall time of the generated controller's call (the C function, entered through cffi).*/
 float step_time_us; /*< [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).*/
 float h1; /*<  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).*/
 uint32_t fallback_count; /*<  Fallbacks flown since arming.*/
 uint32_t deadline_misses; /*<  Real-time mode: physics periods started late since boot (0 in lockstep).*/
 uint8_t controller; /*<  Controller flown.*/
 uint8_t filter_active; /*<  1 while the CBF filter modifies the command.*/
 uint8_t solver_status; /*<  Status of the step.*/
 uint8_t solver_iterations; /*<  SQP iterations of the step.*/
} mavlink_quadcbf_controller_status_t;

#define MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN 32
#define MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN 32
#define MAVLINK_MSG_ID_44001_LEN 32
#define MAVLINK_MSG_ID_44001_MIN_LEN 32

#define MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC 227
#define MAVLINK_MSG_ID_44001_CRC 227



#if MAVLINK_COMMAND_24BIT
#define MAVLINK_MESSAGE_INFO_QUADCBF_CONTROLLER_STATUS { \
    44001, \
    "QUADCBF_CONTROLLER_STATUS", \
    10, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_controller_status_t, time_usec) }, \
         { "decision_time_us", NULL, MAVLINK_TYPE_FLOAT, 0, 8, offsetof(mavlink_quadcbf_controller_status_t, decision_time_us) }, \
         { "step_time_us", NULL, MAVLINK_TYPE_FLOAT, 0, 12, offsetof(mavlink_quadcbf_controller_status_t, step_time_us) }, \
         { "h1", NULL, MAVLINK_TYPE_FLOAT, 0, 16, offsetof(mavlink_quadcbf_controller_status_t, h1) }, \
         { "controller", NULL, MAVLINK_TYPE_UINT8_T, 0, 28, offsetof(mavlink_quadcbf_controller_status_t, controller) }, \
         { "filter_active", NULL, MAVLINK_TYPE_UINT8_T, 0, 29, offsetof(mavlink_quadcbf_controller_status_t, filter_active) }, \
         { "solver_status", NULL, MAVLINK_TYPE_UINT8_T, 0, 30, offsetof(mavlink_quadcbf_controller_status_t, solver_status) }, \
         { "solver_iterations", NULL, MAVLINK_TYPE_UINT8_T, 0, 31, offsetof(mavlink_quadcbf_controller_status_t, solver_iterations) }, \
         { "fallback_count", NULL, MAVLINK_TYPE_UINT32_T, 0, 20, offsetof(mavlink_quadcbf_controller_status_t, fallback_count) }, \
         { "deadline_misses", NULL, MAVLINK_TYPE_UINT32_T, 0, 24, offsetof(mavlink_quadcbf_controller_status_t, deadline_misses) }, \
         } \
}
#else
#define MAVLINK_MESSAGE_INFO_QUADCBF_CONTROLLER_STATUS { \
    "QUADCBF_CONTROLLER_STATUS", \
    10, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_controller_status_t, time_usec) }, \
         { "decision_time_us", NULL, MAVLINK_TYPE_FLOAT, 0, 8, offsetof(mavlink_quadcbf_controller_status_t, decision_time_us) }, \
         { "step_time_us", NULL, MAVLINK_TYPE_FLOAT, 0, 12, offsetof(mavlink_quadcbf_controller_status_t, step_time_us) }, \
         { "h1", NULL, MAVLINK_TYPE_FLOAT, 0, 16, offsetof(mavlink_quadcbf_controller_status_t, h1) }, \
         { "controller", NULL, MAVLINK_TYPE_UINT8_T, 0, 28, offsetof(mavlink_quadcbf_controller_status_t, controller) }, \
         { "filter_active", NULL, MAVLINK_TYPE_UINT8_T, 0, 29, offsetof(mavlink_quadcbf_controller_status_t, filter_active) }, \
         { "solver_status", NULL, MAVLINK_TYPE_UINT8_T, 0, 30, offsetof(mavlink_quadcbf_controller_status_t, solver_status) }, \
         { "solver_iterations", NULL, MAVLINK_TYPE_UINT8_T, 0, 31, offsetof(mavlink_quadcbf_controller_status_t, solver_iterations) }, \
         { "fallback_count", NULL, MAVLINK_TYPE_UINT32_T, 0, 20, offsetof(mavlink_quadcbf_controller_status_t, fallback_count) }, \
         { "deadline_misses", NULL, MAVLINK_TYPE_UINT32_T, 0, 24, offsetof(mavlink_quadcbf_controller_status_t, deadline_misses) }, \
         } \
}
#endif

/**
 * @brief Pack a quadcbf_controller_status message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Time of the step (simulation clock).
 * @param decision_time_us [us] Wall time of the generated controller's call (the C function, entered through cffi).
 * @param step_time_us [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).
 * @param h1  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).
 * @param controller  Controller flown.
 * @param filter_active  1 while the CBF filter modifies the command.
 * @param solver_status  Status of the step.
 * @param solver_iterations  SQP iterations of the step.
 * @param fallback_count  Fallbacks flown since arming.
 * @param deadline_misses  Real-time mode: physics periods started late since boot (0 in lockstep).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_pack(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg,
                               uint64_t time_usec, float decision_time_us, float step_time_us, float h1, uint8_t controller, uint8_t filter_active, uint8_t solver_status, uint8_t solver_iterations, uint32_t fallback_count, uint32_t deadline_misses)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, decision_time_us);
    _mav_put_float(buf, 12, step_time_us);
    _mav_put_float(buf, 16, h1);
    _mav_put_uint32_t(buf, 20, fallback_count);
    _mav_put_uint32_t(buf, 24, deadline_misses);
    _mav_put_uint8_t(buf, 28, controller);
    _mav_put_uint8_t(buf, 29, filter_active);
    _mav_put_uint8_t(buf, 30, solver_status);
    _mav_put_uint8_t(buf, 31, solver_iterations);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#else
    mavlink_quadcbf_controller_status_t packet;
    packet.time_usec = time_usec;
    packet.decision_time_us = decision_time_us;
    packet.step_time_us = step_time_us;
    packet.h1 = h1;
    packet.fallback_count = fallback_count;
    packet.deadline_misses = deadline_misses;
    packet.controller = controller;
    packet.filter_active = filter_active;
    packet.solver_status = solver_status;
    packet.solver_iterations = solver_iterations;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS;
    return mavlink_finalize_message(msg, system_id, component_id, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
}

/**
 * @brief Pack a quadcbf_controller_status message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Time of the step (simulation clock).
 * @param decision_time_us [us] Wall time of the generated controller's call (the C function, entered through cffi).
 * @param step_time_us [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).
 * @param h1  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).
 * @param controller  Controller flown.
 * @param filter_active  1 while the CBF filter modifies the command.
 * @param solver_status  Status of the step.
 * @param solver_iterations  SQP iterations of the step.
 * @param fallback_count  Fallbacks flown since arming.
 * @param deadline_misses  Real-time mode: physics periods started late since boot (0 in lockstep).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_pack_status(uint8_t system_id, uint8_t component_id, mavlink_status_t *_status, mavlink_message_t* msg,
                               uint64_t time_usec, float decision_time_us, float step_time_us, float h1, uint8_t controller, uint8_t filter_active, uint8_t solver_status, uint8_t solver_iterations, uint32_t fallback_count, uint32_t deadline_misses)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, decision_time_us);
    _mav_put_float(buf, 12, step_time_us);
    _mav_put_float(buf, 16, h1);
    _mav_put_uint32_t(buf, 20, fallback_count);
    _mav_put_uint32_t(buf, 24, deadline_misses);
    _mav_put_uint8_t(buf, 28, controller);
    _mav_put_uint8_t(buf, 29, filter_active);
    _mav_put_uint8_t(buf, 30, solver_status);
    _mav_put_uint8_t(buf, 31, solver_iterations);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#else
    mavlink_quadcbf_controller_status_t packet;
    packet.time_usec = time_usec;
    packet.decision_time_us = decision_time_us;
    packet.step_time_us = step_time_us;
    packet.h1 = h1;
    packet.fallback_count = fallback_count;
    packet.deadline_misses = deadline_misses;
    packet.controller = controller;
    packet.filter_active = filter_active;
    packet.solver_status = solver_status;
    packet.solver_iterations = solver_iterations;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS;
#if MAVLINK_CRC_EXTRA
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#else
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#endif
}

/**
 * @brief Pack a quadcbf_controller_status message on a channel
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param time_usec [us] Time of the step (simulation clock).
 * @param decision_time_us [us] Wall time of the generated controller's call (the C function, entered through cffi).
 * @param step_time_us [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).
 * @param h1  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).
 * @param controller  Controller flown.
 * @param filter_active  1 while the CBF filter modifies the command.
 * @param solver_status  Status of the step.
 * @param solver_iterations  SQP iterations of the step.
 * @param fallback_count  Fallbacks flown since arming.
 * @param deadline_misses  Real-time mode: physics periods started late since boot (0 in lockstep).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_pack_chan(uint8_t system_id, uint8_t component_id, uint8_t chan,
                               mavlink_message_t* msg,
                                   uint64_t time_usec,float decision_time_us,float step_time_us,float h1,uint8_t controller,uint8_t filter_active,uint8_t solver_status,uint8_t solver_iterations,uint32_t fallback_count,uint32_t deadline_misses)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, decision_time_us);
    _mav_put_float(buf, 12, step_time_us);
    _mav_put_float(buf, 16, h1);
    _mav_put_uint32_t(buf, 20, fallback_count);
    _mav_put_uint32_t(buf, 24, deadline_misses);
    _mav_put_uint8_t(buf, 28, controller);
    _mav_put_uint8_t(buf, 29, filter_active);
    _mav_put_uint8_t(buf, 30, solver_status);
    _mav_put_uint8_t(buf, 31, solver_iterations);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#else
    mavlink_quadcbf_controller_status_t packet;
    packet.time_usec = time_usec;
    packet.decision_time_us = decision_time_us;
    packet.step_time_us = step_time_us;
    packet.h1 = h1;
    packet.fallback_count = fallback_count;
    packet.deadline_misses = deadline_misses;
    packet.controller = controller;
    packet.filter_active = filter_active;
    packet.solver_status = solver_status;
    packet.solver_iterations = solver_iterations;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS;
    return mavlink_finalize_message_chan(msg, system_id, component_id, chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
}

/**
 * @brief Encode a quadcbf_controller_status struct
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_controller_status C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_encode(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg, const mavlink_quadcbf_controller_status_t* quadcbf_controller_status)
{
    return mavlink_msg_quadcbf_controller_status_pack(system_id, component_id, msg, quadcbf_controller_status->time_usec, quadcbf_controller_status->decision_time_us, quadcbf_controller_status->step_time_us, quadcbf_controller_status->h1, quadcbf_controller_status->controller, quadcbf_controller_status->filter_active, quadcbf_controller_status->solver_status, quadcbf_controller_status->solver_iterations, quadcbf_controller_status->fallback_count, quadcbf_controller_status->deadline_misses);
}

/**
 * @brief Encode a quadcbf_controller_status struct on a channel
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_controller_status C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_encode_chan(uint8_t system_id, uint8_t component_id, uint8_t chan, mavlink_message_t* msg, const mavlink_quadcbf_controller_status_t* quadcbf_controller_status)
{
    return mavlink_msg_quadcbf_controller_status_pack_chan(system_id, component_id, chan, msg, quadcbf_controller_status->time_usec, quadcbf_controller_status->decision_time_us, quadcbf_controller_status->step_time_us, quadcbf_controller_status->h1, quadcbf_controller_status->controller, quadcbf_controller_status->filter_active, quadcbf_controller_status->solver_status, quadcbf_controller_status->solver_iterations, quadcbf_controller_status->fallback_count, quadcbf_controller_status->deadline_misses);
}

/**
 * @brief Encode a quadcbf_controller_status struct with provided status structure
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_controller_status C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_controller_status_encode_status(uint8_t system_id, uint8_t component_id, mavlink_status_t* _status, mavlink_message_t* msg, const mavlink_quadcbf_controller_status_t* quadcbf_controller_status)
{
    return mavlink_msg_quadcbf_controller_status_pack_status(system_id, component_id, _status, msg,  quadcbf_controller_status->time_usec, quadcbf_controller_status->decision_time_us, quadcbf_controller_status->step_time_us, quadcbf_controller_status->h1, quadcbf_controller_status->controller, quadcbf_controller_status->filter_active, quadcbf_controller_status->solver_status, quadcbf_controller_status->solver_iterations, quadcbf_controller_status->fallback_count, quadcbf_controller_status->deadline_misses);
}

/**
 * @brief Send a quadcbf_controller_status message
 * @param chan MAVLink channel to send the message
 *
 * @param time_usec [us] Time of the step (simulation clock).
 * @param decision_time_us [us] Wall time of the generated controller's call (the C function, entered through cffi).
 * @param step_time_us [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).
 * @param h1  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).
 * @param controller  Controller flown.
 * @param filter_active  1 while the CBF filter modifies the command.
 * @param solver_status  Status of the step.
 * @param solver_iterations  SQP iterations of the step.
 * @param fallback_count  Fallbacks flown since arming.
 * @param deadline_misses  Real-time mode: physics periods started late since boot (0 in lockstep).
 */
#ifdef MAVLINK_USE_CONVENIENCE_FUNCTIONS

static inline void mavlink_msg_quadcbf_controller_status_send(mavlink_channel_t chan, uint64_t time_usec, float decision_time_us, float step_time_us, float h1, uint8_t controller, uint8_t filter_active, uint8_t solver_status, uint8_t solver_iterations, uint32_t fallback_count, uint32_t deadline_misses)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, decision_time_us);
    _mav_put_float(buf, 12, step_time_us);
    _mav_put_float(buf, 16, h1);
    _mav_put_uint32_t(buf, 20, fallback_count);
    _mav_put_uint32_t(buf, 24, deadline_misses);
    _mav_put_uint8_t(buf, 28, controller);
    _mav_put_uint8_t(buf, 29, filter_active);
    _mav_put_uint8_t(buf, 30, solver_status);
    _mav_put_uint8_t(buf, 31, solver_iterations);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, buf, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#else
    mavlink_quadcbf_controller_status_t packet;
    packet.time_usec = time_usec;
    packet.decision_time_us = decision_time_us;
    packet.step_time_us = step_time_us;
    packet.h1 = h1;
    packet.fallback_count = fallback_count;
    packet.deadline_misses = deadline_misses;
    packet.controller = controller;
    packet.filter_active = filter_active;
    packet.solver_status = solver_status;
    packet.solver_iterations = solver_iterations;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, (const char *)&packet, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#endif
}

/**
 * @brief Send a quadcbf_controller_status message
 * @param chan MAVLink channel to send the message
 * @param struct The MAVLink struct to serialize
 */
static inline void mavlink_msg_quadcbf_controller_status_send_struct(mavlink_channel_t chan, const mavlink_quadcbf_controller_status_t* quadcbf_controller_status)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    mavlink_msg_quadcbf_controller_status_send(chan, quadcbf_controller_status->time_usec, quadcbf_controller_status->decision_time_us, quadcbf_controller_status->step_time_us, quadcbf_controller_status->h1, quadcbf_controller_status->controller, quadcbf_controller_status->filter_active, quadcbf_controller_status->solver_status, quadcbf_controller_status->solver_iterations, quadcbf_controller_status->fallback_count, quadcbf_controller_status->deadline_misses);
#else
    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, (const char *)quadcbf_controller_status, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#endif
}

#if MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN <= MAVLINK_MAX_PAYLOAD_LEN
/*
  This variant of _send() can be used to save stack space by reusing
  memory from the receive buffer.  The caller provides a
  mavlink_message_t which is the size of a full mavlink message. This
  is usually the receive buffer for the channel, and allows a reply to an
  incoming message with minimum stack space usage.
 */
static inline void mavlink_msg_quadcbf_controller_status_send_buf(mavlink_message_t *msgbuf, mavlink_channel_t chan,  uint64_t time_usec, float decision_time_us, float step_time_us, float h1, uint8_t controller, uint8_t filter_active, uint8_t solver_status, uint8_t solver_iterations, uint32_t fallback_count, uint32_t deadline_misses)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char *buf = (char *)msgbuf;
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, decision_time_us);
    _mav_put_float(buf, 12, step_time_us);
    _mav_put_float(buf, 16, h1);
    _mav_put_uint32_t(buf, 20, fallback_count);
    _mav_put_uint32_t(buf, 24, deadline_misses);
    _mav_put_uint8_t(buf, 28, controller);
    _mav_put_uint8_t(buf, 29, filter_active);
    _mav_put_uint8_t(buf, 30, solver_status);
    _mav_put_uint8_t(buf, 31, solver_iterations);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, buf, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#else
    mavlink_quadcbf_controller_status_t *packet = (mavlink_quadcbf_controller_status_t *)msgbuf;
    packet->time_usec = time_usec;
    packet->decision_time_us = decision_time_us;
    packet->step_time_us = step_time_us;
    packet->h1 = h1;
    packet->fallback_count = fallback_count;
    packet->deadline_misses = deadline_misses;
    packet->controller = controller;
    packet->filter_active = filter_active;
    packet->solver_status = solver_status;
    packet->solver_iterations = solver_iterations;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, (const char *)packet, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_CRC);
#endif
}
#endif

#endif

// MESSAGE QUADCBF_CONTROLLER_STATUS UNPACKING


/**
 * @brief Get field time_usec from quadcbf_controller_status message
 *
 * @return [us] Time of the step (simulation clock).
 */
static inline uint64_t mavlink_msg_quadcbf_controller_status_get_time_usec(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint64_t(msg,  0);
}

/**
 * @brief Get field decision_time_us from quadcbf_controller_status message
 *
 * @return [us] Wall time of the generated controller's call (the C function, entered through cffi).
 */
static inline float mavlink_msg_quadcbf_controller_status_get_decision_time_us(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  8);
}

/**
 * @brief Get field step_time_us from quadcbf_controller_status message
 *
 * @return [us] Wall time of the whole control step in the vehicle loop (obstacle prediction, input checks, the call, latching the command).
 */
static inline float mavlink_msg_quadcbf_controller_status_get_step_time_us(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  12);
}

/**
 * @brief Get field h1 from quadcbf_controller_status message
 *
 * @return  Barrier h1 of the closest obstacle (closed form; NaN for the MPCs).
 */
static inline float mavlink_msg_quadcbf_controller_status_get_h1(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  16);
}

/**
 * @brief Get field controller from quadcbf_controller_status message
 *
 * @return  Controller flown.
 */
static inline uint8_t mavlink_msg_quadcbf_controller_status_get_controller(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  28);
}

/**
 * @brief Get field filter_active from quadcbf_controller_status message
 *
 * @return  1 while the CBF filter modifies the command.
 */
static inline uint8_t mavlink_msg_quadcbf_controller_status_get_filter_active(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  29);
}

/**
 * @brief Get field solver_status from quadcbf_controller_status message
 *
 * @return  Status of the step.
 */
static inline uint8_t mavlink_msg_quadcbf_controller_status_get_solver_status(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  30);
}

/**
 * @brief Get field solver_iterations from quadcbf_controller_status message
 *
 * @return  SQP iterations of the step.
 */
static inline uint8_t mavlink_msg_quadcbf_controller_status_get_solver_iterations(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  31);
}

/**
 * @brief Get field fallback_count from quadcbf_controller_status message
 *
 * @return  Fallbacks flown since arming.
 */
static inline uint32_t mavlink_msg_quadcbf_controller_status_get_fallback_count(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint32_t(msg,  20);
}

/**
 * @brief Get field deadline_misses from quadcbf_controller_status message
 *
 * @return  Real-time mode: physics periods started late since boot (0 in lockstep).
 */
static inline uint32_t mavlink_msg_quadcbf_controller_status_get_deadline_misses(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint32_t(msg,  24);
}

/**
 * @brief Decode a quadcbf_controller_status message into a struct
 *
 * @param msg The message to decode
 * @param quadcbf_controller_status C-struct to decode the message contents into
 */
static inline void mavlink_msg_quadcbf_controller_status_decode(const mavlink_message_t* msg, mavlink_quadcbf_controller_status_t* quadcbf_controller_status)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    quadcbf_controller_status->time_usec = mavlink_msg_quadcbf_controller_status_get_time_usec(msg);
    quadcbf_controller_status->decision_time_us = mavlink_msg_quadcbf_controller_status_get_decision_time_us(msg);
    quadcbf_controller_status->step_time_us = mavlink_msg_quadcbf_controller_status_get_step_time_us(msg);
    quadcbf_controller_status->h1 = mavlink_msg_quadcbf_controller_status_get_h1(msg);
    quadcbf_controller_status->fallback_count = mavlink_msg_quadcbf_controller_status_get_fallback_count(msg);
    quadcbf_controller_status->deadline_misses = mavlink_msg_quadcbf_controller_status_get_deadline_misses(msg);
    quadcbf_controller_status->controller = mavlink_msg_quadcbf_controller_status_get_controller(msg);
    quadcbf_controller_status->filter_active = mavlink_msg_quadcbf_controller_status_get_filter_active(msg);
    quadcbf_controller_status->solver_status = mavlink_msg_quadcbf_controller_status_get_solver_status(msg);
    quadcbf_controller_status->solver_iterations = mavlink_msg_quadcbf_controller_status_get_solver_iterations(msg);
#else
        uint8_t len = msg->len < MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN? msg->len : MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN;
        memset(quadcbf_controller_status, 0, MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS_LEN);
    memcpy(quadcbf_controller_status, _MAV_PAYLOAD(msg), len);
#endif
}
