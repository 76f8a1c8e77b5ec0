#pragma once
// MESSAGE QUADCBF_LOCKSTEP PACKING

#include <stdint.h>

#define MAVLINK_MSG_ID_QUADCBF_LOCKSTEP 44002


typedef struct __mavlink_quadcbf_lockstep_t {
 uint64_t time_usec; /*< [us] Simulation time granted, or reached.*/
 uint8_t target_system; /*<  System ID (0: broadcast).*/
 uint8_t target_component; /*<  Component ID (0: broadcast).*/
} mavlink_quadcbf_lockstep_t;

#define MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN 10
#define MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN 10
#define MAVLINK_MSG_ID_44002_LEN 10
#define MAVLINK_MSG_ID_44002_MIN_LEN 10

#define MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC 239
#define MAVLINK_MSG_ID_44002_CRC 239



#if MAVLINK_COMMAND_24BIT
#define MAVLINK_MESSAGE_INFO_QUADCBF_LOCKSTEP { \
    44002, \
    "QUADCBF_LOCKSTEP", \
    3, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_lockstep_t, time_usec) }, \
         { "target_system", NULL, MAVLINK_TYPE_UINT8_T, 0, 8, offsetof(mavlink_quadcbf_lockstep_t, target_system) }, \
         { "target_component", NULL, MAVLINK_TYPE_UINT8_T, 0, 9, offsetof(mavlink_quadcbf_lockstep_t, target_component) }, \
         } \
}
#else
#define MAVLINK_MESSAGE_INFO_QUADCBF_LOCKSTEP { \
    "QUADCBF_LOCKSTEP", \
    3, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_lockstep_t, time_usec) }, \
         { "target_system", NULL, MAVLINK_TYPE_UINT8_T, 0, 8, offsetof(mavlink_quadcbf_lockstep_t, target_system) }, \
         { "target_component", NULL, MAVLINK_TYPE_UINT8_T, 0, 9, offsetof(mavlink_quadcbf_lockstep_t, target_component) }, \
         } \
}
#endif

/**
 * @brief Pack a quadcbf_lockstep message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Simulation time granted, or reached.
 * @param target_system  System ID (0: broadcast).
 * @param target_component  Component ID (0: broadcast).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_pack(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg,
                               uint64_t time_usec, uint8_t target_system, uint8_t target_component)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_uint8_t(buf, 8, target_system);
    _mav_put_uint8_t(buf, 9, target_component);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#else
    mavlink_quadcbf_lockstep_t packet;
    packet.time_usec = time_usec;
    packet.target_system = target_system;
    packet.target_component = target_component;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_LOCKSTEP;
    return mavlink_finalize_message(msg, system_id, component_id, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
}

/**
 * @brief Pack a quadcbf_lockstep message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Simulation time granted, or reached.
 * @param target_system  System ID (0: broadcast).
 * @param target_component  Component ID (0: broadcast).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_pack_status(uint8_t system_id, uint8_t component_id, mavlink_status_t *_status, mavlink_message_t* msg,
                               uint64_t time_usec, uint8_t target_system, uint8_t target_component)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_uint8_t(buf, 8, target_system);
    _mav_put_uint8_t(buf, 9, target_component);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#else
    mavlink_quadcbf_lockstep_t packet;
    packet.time_usec = time_usec;
    packet.target_system = target_system;
    packet.target_component = target_component;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_LOCKSTEP;
#if MAVLINK_CRC_EXTRA
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#else
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#endif
}

/**
 * @brief Pack a quadcbf_lockstep message on a channel
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param time_usec [us] Simulation time granted, or reached.
 * @param target_system  System ID (0: broadcast).
 * @param target_component  Component ID (0: broadcast).
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_pack_chan(uint8_t system_id, uint8_t component_id, uint8_t chan,
                               mavlink_message_t* msg,
                                   uint64_t time_usec,uint8_t target_system,uint8_t target_component)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_uint8_t(buf, 8, target_system);
    _mav_put_uint8_t(buf, 9, target_component);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#else
    mavlink_quadcbf_lockstep_t packet;
    packet.time_usec = time_usec;
    packet.target_system = target_system;
    packet.target_component = target_component;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_LOCKSTEP;
    return mavlink_finalize_message_chan(msg, system_id, component_id, chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
}

/**
 * @brief Encode a quadcbf_lockstep struct
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_lockstep C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_encode(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg, const mavlink_quadcbf_lockstep_t* quadcbf_lockstep)
{
    return mavlink_msg_quadcbf_lockstep_pack(system_id, component_id, msg, quadcbf_lockstep->time_usec, quadcbf_lockstep->target_system, quadcbf_lockstep->target_component);
}

/**
 * @brief Encode a quadcbf_lockstep struct on a channel
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_lockstep C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_encode_chan(uint8_t system_id, uint8_t component_id, uint8_t chan, mavlink_message_t* msg, const mavlink_quadcbf_lockstep_t* quadcbf_lockstep)
{
    return mavlink_msg_quadcbf_lockstep_pack_chan(system_id, component_id, chan, msg, quadcbf_lockstep->time_usec, quadcbf_lockstep->target_system, quadcbf_lockstep->target_component);
}

/**
 * @brief Encode a quadcbf_lockstep struct with provided status structure
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_lockstep C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_lockstep_encode_status(uint8_t system_id, uint8_t component_id, mavlink_status_t* _status, mavlink_message_t* msg, const mavlink_quadcbf_lockstep_t* quadcbf_lockstep)
{
    return mavlink_msg_quadcbf_lockstep_pack_status(system_id, component_id, _status, msg,  quadcbf_lockstep->time_usec, quadcbf_lockstep->target_system, quadcbf_lockstep->target_component);
}

/**
 * @brief Send a quadcbf_lockstep message
 * @param chan MAVLink channel to send the message
 *
 * @param time_usec [us] Simulation time granted, or reached.
 * @param target_system  System ID (0: broadcast).
 * @param target_component  Component ID (0: broadcast).
 */
#ifdef MAVLINK_USE_CONVENIENCE_FUNCTIONS

static inline void mavlink_msg_quadcbf_lockstep_send(mavlink_channel_t chan, uint64_t time_usec, uint8_t target_system, uint8_t target_component)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_uint8_t(buf, 8, target_system);
    _mav_put_uint8_t(buf, 9, target_component);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP, buf, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#else
    mavlink_quadcbf_lockstep_t packet;
    packet.time_usec = time_usec;
    packet.target_system = target_system;
    packet.target_component = target_component;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP, (const char *)&packet, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#endif
}

/**
 * @brief Send a quadcbf_lockstep message
 * @param chan MAVLink channel to send the message
 * @param struct The MAVLink struct to serialize
 */
static inline void mavlink_msg_quadcbf_lockstep_send_struct(mavlink_channel_t chan, const mavlink_quadcbf_lockstep_t* quadcbf_lockstep)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    mavlink_msg_quadcbf_lockstep_send(chan, quadcbf_lockstep->time_usec, quadcbf_lockstep->target_system, quadcbf_lockstep->target_component);
#else
    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP, (const char *)quadcbf_lockstep, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#endif
}

#if MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN <= MAVLINK_MAX_PAYLOAD_LEN
/*
  This variant of _send() can be used to save stack space by reusing
  memory from the receive buffer.  The caller provides a
  mavlink_message_t which is the size of a full mavlink message. This
  is usually the receive buffer for the channel, and allows a reply to an
  incoming message with minimum stack space usage.
 */
static inline void mavlink_msg_quadcbf_lockstep_send_buf(mavlink_message_t *msgbuf, mavlink_channel_t chan,  uint64_t time_usec, uint8_t target_system, uint8_t target_component)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char *buf = (char *)msgbuf;
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_uint8_t(buf, 8, target_system);
    _mav_put_uint8_t(buf, 9, target_component);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP, buf, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#else
    mavlink_quadcbf_lockstep_t *packet = (mavlink_quadcbf_lockstep_t *)msgbuf;
    packet->time_usec = time_usec;
    packet->target_system = target_system;
    packet->target_component = target_component;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP, (const char *)packet, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_CRC);
#endif
}
#endif

#endif

// MESSAGE QUADCBF_LOCKSTEP UNPACKING


/**
 * @brief Get field time_usec from quadcbf_lockstep message
 *
 * @return [us] Simulation time granted, or reached.
 */
static inline uint64_t mavlink_msg_quadcbf_lockstep_get_time_usec(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint64_t(msg,  0);
}

/**
 * @brief Get field target_system from quadcbf_lockstep message
 *
 * @return  System ID (0: broadcast).
 */
static inline uint8_t mavlink_msg_quadcbf_lockstep_get_target_system(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  8);
}

/**
 * @brief Get field target_component from quadcbf_lockstep message
 *
 * @return  Component ID (0: broadcast).
 */
static inline uint8_t mavlink_msg_quadcbf_lockstep_get_target_component(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  9);
}

/**
 * @brief Decode a quadcbf_lockstep message into a struct
 *
 * @param msg The message to decode
 * @param quadcbf_lockstep C-struct to decode the message contents into
 */
static inline void mavlink_msg_quadcbf_lockstep_decode(const mavlink_message_t* msg, mavlink_quadcbf_lockstep_t* quadcbf_lockstep)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    quadcbf_lockstep->time_usec = mavlink_msg_quadcbf_lockstep_get_time_usec(msg);
    quadcbf_lockstep->target_system = mavlink_msg_quadcbf_lockstep_get_target_system(msg);
    quadcbf_lockstep->target_component = mavlink_msg_quadcbf_lockstep_get_target_component(msg);
#else
        uint8_t len = msg->len < MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN? msg->len : MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN;
        memset(quadcbf_lockstep, 0, MAVLINK_MSG_ID_QUADCBF_LOCKSTEP_LEN);
    memcpy(quadcbf_lockstep, _MAV_PAYLOAD(msg), len);
#endif
}
