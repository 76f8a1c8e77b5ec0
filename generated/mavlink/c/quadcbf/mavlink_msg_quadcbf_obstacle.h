#pragma once
// MESSAGE QUADCBF_OBSTACLE PACKING

#include <stdint.h>

#define MAVLINK_MSG_ID_QUADCBF_OBSTACLE 44000


typedef struct __mavlink_quadcbf_obstacle_t {
 uint64_t time_usec; /*< [us] Time of the state (simulation clock).*/
 float x; /*< [m] North.*/
 float y; /*< [m] East.*/
 float z; /*< [m] Down.*/
 float vx; /*< [m/s] North velocity.*/
 float vy; /*< [m/s] East velocity.*/
 float vz; /*< [m/s] Down velocity.*/
 float ax; /*< [m/s/s] North acceleration.*/
 float ay; /*< [m/s/s] East acceleration.*/
 float az; /*< [m/s/s] Down acceleration.*/
 float radius; /*< [m] Radius.*/
 uint8_t target_system; /*<  System ID.*/
 uint8_t target_component; /*<  Component ID.*/
 uint8_t slot; /*<  Obstacle slot, 0-based.*/
 uint8_t active; /*<  1: obstacle present; 0: clear the slot.*/
} mavlink_quadcbf_obstacle_t;

#define MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN 52
#define MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN 52
#define MAVLINK_MSG_ID_44000_LEN 52
#define MAVLINK_MSG_ID_44000_MIN_LEN 52

#define MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC 46
#define MAVLINK_MSG_ID_44000_CRC 46



#if MAVLINK_COMMAND_24BIT
#define MAVLINK_MESSAGE_INFO_QUADCBF_OBSTACLE { \
    44000, \
    "QUADCBF_OBSTACLE", \
    15, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_obstacle_t, time_usec) }, \
         { "target_system", NULL, MAVLINK_TYPE_UINT8_T, 0, 48, offsetof(mavlink_quadcbf_obstacle_t, target_system) }, \
         { "target_component", NULL, MAVLINK_TYPE_UINT8_T, 0, 49, offsetof(mavlink_quadcbf_obstacle_t, target_component) }, \
         { "slot", NULL, MAVLINK_TYPE_UINT8_T, 0, 50, offsetof(mavlink_quadcbf_obstacle_t, slot) }, \
         { "active", NULL, MAVLINK_TYPE_UINT8_T, 0, 51, offsetof(mavlink_quadcbf_obstacle_t, active) }, \
         { "x", NULL, MAVLINK_TYPE_FLOAT, 0, 8, offsetof(mavlink_quadcbf_obstacle_t, x) }, \
         { "y", NULL, MAVLINK_TYPE_FLOAT, 0, 12, offsetof(mavlink_quadcbf_obstacle_t, y) }, \
         { "z", NULL, MAVLINK_TYPE_FLOAT, 0, 16, offsetof(mavlink_quadcbf_obstacle_t, z) }, \
         { "vx", NULL, MAVLINK_TYPE_FLOAT, 0, 20, offsetof(mavlink_quadcbf_obstacle_t, vx) }, \
         { "vy", NULL, MAVLINK_TYPE_FLOAT, 0, 24, offsetof(mavlink_quadcbf_obstacle_t, vy) }, \
         { "vz", NULL, MAVLINK_TYPE_FLOAT, 0, 28, offsetof(mavlink_quadcbf_obstacle_t, vz) }, \
         { "ax", NULL, MAVLINK_TYPE_FLOAT, 0, 32, offsetof(mavlink_quadcbf_obstacle_t, ax) }, \
         { "ay", NULL, MAVLINK_TYPE_FLOAT, 0, 36, offsetof(mavlink_quadcbf_obstacle_t, ay) }, \
         { "az", NULL, MAVLINK_TYPE_FLOAT, 0, 40, offsetof(mavlink_quadcbf_obstacle_t, az) }, \
         { "radius", NULL, MAVLINK_TYPE_FLOAT, 0, 44, offsetof(mavlink_quadcbf_obstacle_t, radius) }, \
         } \
}
#else
#define MAVLINK_MESSAGE_INFO_QUADCBF_OBSTACLE { \
    "QUADCBF_OBSTACLE", \
    15, \
    {  { "time_usec", NULL, MAVLINK_TYPE_UINT64_T, 0, 0, offsetof(mavlink_quadcbf_obstacle_t, time_usec) }, \
         { "target_system", NULL, MAVLINK_TYPE_UINT8_T, 0, 48, offsetof(mavlink_quadcbf_obstacle_t, target_system) }, \
         { "target_component", NULL, MAVLINK_TYPE_UINT8_T, 0, 49, offsetof(mavlink_quadcbf_obstacle_t, target_component) }, \
         { "slot", NULL, MAVLINK_TYPE_UINT8_T, 0, 50, offsetof(mavlink_quadcbf_obstacle_t, slot) }, \
         { "active", NULL, MAVLINK_TYPE_UINT8_T, 0, 51, offsetof(mavlink_quadcbf_obstacle_t, active) }, \
         { "x", NULL, MAVLINK_TYPE_FLOAT, 0, 8, offsetof(mavlink_quadcbf_obstacle_t, x) }, \
         { "y", NULL, MAVLINK_TYPE_FLOAT, 0, 12, offsetof(mavlink_quadcbf_obstacle_t, y) }, \
         { "z", NULL, MAVLINK_TYPE_FLOAT, 0, 16, offsetof(mavlink_quadcbf_obstacle_t, z) }, \
         { "vx", NULL, MAVLINK_TYPE_FLOAT, 0, 20, offsetof(mavlink_quadcbf_obstacle_t, vx) }, \
         { "vy", NULL, MAVLINK_TYPE_FLOAT, 0, 24, offsetof(mavlink_quadcbf_obstacle_t, vy) }, \
         { "vz", NULL, MAVLINK_TYPE_FLOAT, 0, 28, offsetof(mavlink_quadcbf_obstacle_t, vz) }, \
         { "ax", NULL, MAVLINK_TYPE_FLOAT, 0, 32, offsetof(mavlink_quadcbf_obstacle_t, ax) }, \
         { "ay", NULL, MAVLINK_TYPE_FLOAT, 0, 36, offsetof(mavlink_quadcbf_obstacle_t, ay) }, \
         { "az", NULL, MAVLINK_TYPE_FLOAT, 0, 40, offsetof(mavlink_quadcbf_obstacle_t, az) }, \
         { "radius", NULL, MAVLINK_TYPE_FLOAT, 0, 44, offsetof(mavlink_quadcbf_obstacle_t, radius) }, \
         } \
}
#endif

/**
 * @brief Pack a quadcbf_obstacle message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Time of the state (simulation clock).
 * @param target_system  System ID.
 * @param target_component  Component ID.
 * @param slot  Obstacle slot, 0-based.
 * @param active  1: obstacle present; 0: clear the slot.
 * @param x [m] North.
 * @param y [m] East.
 * @param z [m] Down.
 * @param vx [m/s] North velocity.
 * @param vy [m/s] East velocity.
 * @param vz [m/s] Down velocity.
 * @param ax [m/s/s] North acceleration.
 * @param ay [m/s/s] East acceleration.
 * @param az [m/s/s] Down acceleration.
 * @param radius [m] Radius.
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_pack(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg,
                               uint64_t time_usec, uint8_t target_system, uint8_t target_component, uint8_t slot, uint8_t active, float x, float y, float z, float vx, float vy, float vz, float ax, float ay, float az, float radius)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, x);
    _mav_put_float(buf, 12, y);
    _mav_put_float(buf, 16, z);
    _mav_put_float(buf, 20, vx);
    _mav_put_float(buf, 24, vy);
    _mav_put_float(buf, 28, vz);
    _mav_put_float(buf, 32, ax);
    _mav_put_float(buf, 36, ay);
    _mav_put_float(buf, 40, az);
    _mav_put_float(buf, 44, radius);
    _mav_put_uint8_t(buf, 48, target_system);
    _mav_put_uint8_t(buf, 49, target_component);
    _mav_put_uint8_t(buf, 50, slot);
    _mav_put_uint8_t(buf, 51, active);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#else
    mavlink_quadcbf_obstacle_t packet;
    packet.time_usec = time_usec;
    packet.x = x;
    packet.y = y;
    packet.z = z;
    packet.vx = vx;
    packet.vy = vy;
    packet.vz = vz;
    packet.ax = ax;
    packet.ay = ay;
    packet.az = az;
    packet.radius = radius;
    packet.target_system = target_system;
    packet.target_component = target_component;
    packet.slot = slot;
    packet.active = active;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_OBSTACLE;
    return mavlink_finalize_message(msg, system_id, component_id, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
}

/**
 * @brief Pack a quadcbf_obstacle message
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 *
 * @param time_usec [us] Time of the state (simulation clock).
 * @param target_system  System ID.
 * @param target_component  Component ID.
 * @param slot  Obstacle slot, 0-based.
 * @param active  1: obstacle present; 0: clear the slot.
 * @param x [m] North.
 * @param y [m] East.
 * @param z [m] Down.
 * @param vx [m/s] North velocity.
 * @param vy [m/s] East velocity.
 * @param vz [m/s] Down velocity.
 * @param ax [m/s/s] North acceleration.
 * @param ay [m/s/s] East acceleration.
 * @param az [m/s/s] Down acceleration.
 * @param radius [m] Radius.
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_pack_status(uint8_t system_id, uint8_t component_id, mavlink_status_t *_status, mavlink_message_t* msg,
                               uint64_t time_usec, uint8_t target_system, uint8_t target_component, uint8_t slot, uint8_t active, float x, float y, float z, float vx, float vy, float vz, float ax, float ay, float az, float radius)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, x);
    _mav_put_float(buf, 12, y);
    _mav_put_float(buf, 16, z);
    _mav_put_float(buf, 20, vx);
    _mav_put_float(buf, 24, vy);
    _mav_put_float(buf, 28, vz);
    _mav_put_float(buf, 32, ax);
    _mav_put_float(buf, 36, ay);
    _mav_put_float(buf, 40, az);
    _mav_put_float(buf, 44, radius);
    _mav_put_uint8_t(buf, 48, target_system);
    _mav_put_uint8_t(buf, 49, target_component);
    _mav_put_uint8_t(buf, 50, slot);
    _mav_put_uint8_t(buf, 51, active);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#else
    mavlink_quadcbf_obstacle_t packet;
    packet.time_usec = time_usec;
    packet.x = x;
    packet.y = y;
    packet.z = z;
    packet.vx = vx;
    packet.vy = vy;
    packet.vz = vz;
    packet.ax = ax;
    packet.ay = ay;
    packet.az = az;
    packet.radius = radius;
    packet.target_system = target_system;
    packet.target_component = target_component;
    packet.slot = slot;
    packet.active = active;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_OBSTACLE;
#if MAVLINK_CRC_EXTRA
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#else
    return mavlink_finalize_message_buffer(msg, system_id, component_id, _status, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#endif
}

/**
 * @brief Pack a quadcbf_obstacle message on a channel
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param time_usec [us] Time of the state (simulation clock).
 * @param target_system  System ID.
 * @param target_component  Component ID.
 * @param slot  Obstacle slot, 0-based.
 * @param active  1: obstacle present; 0: clear the slot.
 * @param x [m] North.
 * @param y [m] East.
 * @param z [m] Down.
 * @param vx [m/s] North velocity.
 * @param vy [m/s] East velocity.
 * @param vz [m/s] Down velocity.
 * @param ax [m/s/s] North acceleration.
 * @param ay [m/s/s] East acceleration.
 * @param az [m/s/s] Down acceleration.
 * @param radius [m] Radius.
 * @return length of the message in bytes (excluding serial stream start sign)
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_pack_chan(uint8_t system_id, uint8_t component_id, uint8_t chan,
                               mavlink_message_t* msg,
                                   uint64_t time_usec,uint8_t target_system,uint8_t target_component,uint8_t slot,uint8_t active,float x,float y,float z,float vx,float vy,float vz,float ax,float ay,float az,float radius)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, x);
    _mav_put_float(buf, 12, y);
    _mav_put_float(buf, 16, z);
    _mav_put_float(buf, 20, vx);
    _mav_put_float(buf, 24, vy);
    _mav_put_float(buf, 28, vz);
    _mav_put_float(buf, 32, ax);
    _mav_put_float(buf, 36, ay);
    _mav_put_float(buf, 40, az);
    _mav_put_float(buf, 44, radius);
    _mav_put_uint8_t(buf, 48, target_system);
    _mav_put_uint8_t(buf, 49, target_component);
    _mav_put_uint8_t(buf, 50, slot);
    _mav_put_uint8_t(buf, 51, active);

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), buf, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#else
    mavlink_quadcbf_obstacle_t packet;
    packet.time_usec = time_usec;
    packet.x = x;
    packet.y = y;
    packet.z = z;
    packet.vx = vx;
    packet.vy = vy;
    packet.vz = vz;
    packet.ax = ax;
    packet.ay = ay;
    packet.az = az;
    packet.radius = radius;
    packet.target_system = target_system;
    packet.target_component = target_component;
    packet.slot = slot;
    packet.active = active;

        memcpy(_MAV_PAYLOAD_NON_CONST(msg), &packet, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
#endif

    msg->msgid = MAVLINK_MSG_ID_QUADCBF_OBSTACLE;
    return mavlink_finalize_message_chan(msg, system_id, component_id, chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
}

/**
 * @brief Encode a quadcbf_obstacle struct
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_obstacle C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_encode(uint8_t system_id, uint8_t component_id, mavlink_message_t* msg, const mavlink_quadcbf_obstacle_t* quadcbf_obstacle)
{
    return mavlink_msg_quadcbf_obstacle_pack(system_id, component_id, msg, quadcbf_obstacle->time_usec, quadcbf_obstacle->target_system, quadcbf_obstacle->target_component, quadcbf_obstacle->slot, quadcbf_obstacle->active, quadcbf_obstacle->x, quadcbf_obstacle->y, quadcbf_obstacle->z, quadcbf_obstacle->vx, quadcbf_obstacle->vy, quadcbf_obstacle->vz, quadcbf_obstacle->ax, quadcbf_obstacle->ay, quadcbf_obstacle->az, quadcbf_obstacle->radius);
}

/**
 * @brief Encode a quadcbf_obstacle struct on a channel
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param chan The MAVLink channel this message will be sent over
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_obstacle C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_encode_chan(uint8_t system_id, uint8_t component_id, uint8_t chan, mavlink_message_t* msg, const mavlink_quadcbf_obstacle_t* quadcbf_obstacle)
{
    return mavlink_msg_quadcbf_obstacle_pack_chan(system_id, component_id, chan, msg, quadcbf_obstacle->time_usec, quadcbf_obstacle->target_system, quadcbf_obstacle->target_component, quadcbf_obstacle->slot, quadcbf_obstacle->active, quadcbf_obstacle->x, quadcbf_obstacle->y, quadcbf_obstacle->z, quadcbf_obstacle->vx, quadcbf_obstacle->vy, quadcbf_obstacle->vz, quadcbf_obstacle->ax, quadcbf_obstacle->ay, quadcbf_obstacle->az, quadcbf_obstacle->radius);
}

/**
 * @brief Encode a quadcbf_obstacle struct with provided status structure
 *
 * @param system_id ID of this system
 * @param component_id ID of this component (e.g. 200 for IMU)
 * @param status MAVLink status structure
 * @param msg The MAVLink message to compress the data into
 * @param quadcbf_obstacle C-struct to read the message contents from
 */
static inline uint16_t mavlink_msg_quadcbf_obstacle_encode_status(uint8_t system_id, uint8_t component_id, mavlink_status_t* _status, mavlink_message_t* msg, const mavlink_quadcbf_obstacle_t* quadcbf_obstacle)
{
    return mavlink_msg_quadcbf_obstacle_pack_status(system_id, component_id, _status, msg,  quadcbf_obstacle->time_usec, quadcbf_obstacle->target_system, quadcbf_obstacle->target_component, quadcbf_obstacle->slot, quadcbf_obstacle->active, quadcbf_obstacle->x, quadcbf_obstacle->y, quadcbf_obstacle->z, quadcbf_obstacle->vx, quadcbf_obstacle->vy, quadcbf_obstacle->vz, quadcbf_obstacle->ax, quadcbf_obstacle->ay, quadcbf_obstacle->az, quadcbf_obstacle->radius);
}

/**
 * @brief Send a quadcbf_obstacle message
 * @param chan MAVLink channel to send the message
 *
 * @param time_usec [us] Time of the state (simulation clock).
 * @param target_system  System ID.
 * @param target_component  Component ID.
 * @param slot  Obstacle slot, 0-based.
 * @param active  1: obstacle present; 0: clear the slot.
 * @param x [m] North.
 * @param y [m] East.
 * @param z [m] Down.
 * @param vx [m/s] North velocity.
 * @param vy [m/s] East velocity.
 * @param vz [m/s] Down velocity.
 * @param ax [m/s/s] North acceleration.
 * @param ay [m/s/s] East acceleration.
 * @param az [m/s/s] Down acceleration.
 * @param radius [m] Radius.
 */
#ifdef MAVLINK_USE_CONVENIENCE_FUNCTIONS

static inline void mavlink_msg_quadcbf_obstacle_send(mavlink_channel_t chan, uint64_t time_usec, uint8_t target_system, uint8_t target_component, uint8_t slot, uint8_t active, float x, float y, float z, float vx, float vy, float vz, float ax, float ay, float az, float radius)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char buf[MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN];
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, x);
    _mav_put_float(buf, 12, y);
    _mav_put_float(buf, 16, z);
    _mav_put_float(buf, 20, vx);
    _mav_put_float(buf, 24, vy);
    _mav_put_float(buf, 28, vz);
    _mav_put_float(buf, 32, ax);
    _mav_put_float(buf, 36, ay);
    _mav_put_float(buf, 40, az);
    _mav_put_float(buf, 44, radius);
    _mav_put_uint8_t(buf, 48, target_system);
    _mav_put_uint8_t(buf, 49, target_component);
    _mav_put_uint8_t(buf, 50, slot);
    _mav_put_uint8_t(buf, 51, active);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE, buf, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#else
    mavlink_quadcbf_obstacle_t packet;
    packet.time_usec = time_usec;
    packet.x = x;
    packet.y = y;
    packet.z = z;
    packet.vx = vx;
    packet.vy = vy;
    packet.vz = vz;
    packet.ax = ax;
    packet.ay = ay;
    packet.az = az;
    packet.radius = radius;
    packet.target_system = target_system;
    packet.target_component = target_component;
    packet.slot = slot;
    packet.active = active;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE, (const char *)&packet, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#endif
}

/**
 * @brief Send a quadcbf_obstacle message
 * @param chan MAVLink channel to send the message
 * @param struct The MAVLink struct to serialize
 */
static inline void mavlink_msg_quadcbf_obstacle_send_struct(mavlink_channel_t chan, const mavlink_quadcbf_obstacle_t* quadcbf_obstacle)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    mavlink_msg_quadcbf_obstacle_send(chan, quadcbf_obstacle->time_usec, quadcbf_obstacle->target_system, quadcbf_obstacle->target_component, quadcbf_obstacle->slot, quadcbf_obstacle->active, quadcbf_obstacle->x, quadcbf_obstacle->y, quadcbf_obstacle->z, quadcbf_obstacle->vx, quadcbf_obstacle->vy, quadcbf_obstacle->vz, quadcbf_obstacle->ax, quadcbf_obstacle->ay, quadcbf_obstacle->az, quadcbf_obstacle->radius);
#else
    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE, (const char *)quadcbf_obstacle, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#endif
}

#if MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN <= MAVLINK_MAX_PAYLOAD_LEN
/*
  This variant of _send() can be used to save stack space by reusing
  memory from the receive buffer.  The caller provides a
  mavlink_message_t which is the size of a full mavlink message. This
  is usually the receive buffer for the channel, and allows a reply to an
  incoming message with minimum stack space usage.
 */
static inline void mavlink_msg_quadcbf_obstacle_send_buf(mavlink_message_t *msgbuf, mavlink_channel_t chan,  uint64_t time_usec, uint8_t target_system, uint8_t target_component, uint8_t slot, uint8_t active, float x, float y, float z, float vx, float vy, float vz, float ax, float ay, float az, float radius)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    char *buf = (char *)msgbuf;
    _mav_put_uint64_t(buf, 0, time_usec);
    _mav_put_float(buf, 8, x);
    _mav_put_float(buf, 12, y);
    _mav_put_float(buf, 16, z);
    _mav_put_float(buf, 20, vx);
    _mav_put_float(buf, 24, vy);
    _mav_put_float(buf, 28, vz);
    _mav_put_float(buf, 32, ax);
    _mav_put_float(buf, 36, ay);
    _mav_put_float(buf, 40, az);
    _mav_put_float(buf, 44, radius);
    _mav_put_uint8_t(buf, 48, target_system);
    _mav_put_uint8_t(buf, 49, target_component);
    _mav_put_uint8_t(buf, 50, slot);
    _mav_put_uint8_t(buf, 51, active);

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE, buf, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#else
    mavlink_quadcbf_obstacle_t *packet = (mavlink_quadcbf_obstacle_t *)msgbuf;
    packet->time_usec = time_usec;
    packet->x = x;
    packet->y = y;
    packet->z = z;
    packet->vx = vx;
    packet->vy = vy;
    packet->vz = vz;
    packet->ax = ax;
    packet->ay = ay;
    packet->az = az;
    packet->radius = radius;
    packet->target_system = target_system;
    packet->target_component = target_component;
    packet->slot = slot;
    packet->active = active;

    _mav_finalize_message_chan_send(chan, MAVLINK_MSG_ID_QUADCBF_OBSTACLE, (const char *)packet, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_MIN_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_CRC);
#endif
}
#endif

#endif

// MESSAGE QUADCBF_OBSTACLE UNPACKING


/**
 * @brief Get field time_usec from quadcbf_obstacle message
 *
 * @return [us] Time of the state (simulation clock).
 */
static inline uint64_t mavlink_msg_quadcbf_obstacle_get_time_usec(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint64_t(msg,  0);
}

/**
 * @brief Get field target_system from quadcbf_obstacle message
 *
 * @return  System ID.
 */
static inline uint8_t mavlink_msg_quadcbf_obstacle_get_target_system(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  48);
}

/**
 * @brief Get field target_component from quadcbf_obstacle message
 *
 * @return  Component ID.
 */
static inline uint8_t mavlink_msg_quadcbf_obstacle_get_target_component(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  49);
}

/**
 * @brief Get field slot from quadcbf_obstacle message
 *
 * @return  Obstacle slot, 0-based.
 */
static inline uint8_t mavlink_msg_quadcbf_obstacle_get_slot(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  50);
}

/**
 * @brief Get field active from quadcbf_obstacle message
 *
 * @return  1: obstacle present; 0: clear the slot.
 */
static inline uint8_t mavlink_msg_quadcbf_obstacle_get_active(const mavlink_message_t* msg)
{
    return _MAV_RETURN_uint8_t(msg,  51);
}

/**
 * @brief Get field x from quadcbf_obstacle message
 *
 * @return [m] North.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_x(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  8);
}

/**
 * @brief Get field y from quadcbf_obstacle message
 *
 * @return [m] East.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_y(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  12);
}

/**
 * @brief Get field z from quadcbf_obstacle message
 *
 * @return [m] Down.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_z(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  16);
}

/**
 * @brief Get field vx from quadcbf_obstacle message
 *
 * @return [m/s] North velocity.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_vx(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  20);
}

/**
 * @brief Get field vy from quadcbf_obstacle message
 *
 * @return [m/s] East velocity.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_vy(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  24);
}

/**
 * @brief Get field vz from quadcbf_obstacle message
 *
 * @return [m/s] Down velocity.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_vz(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  28);
}

/**
 * @brief Get field ax from quadcbf_obstacle message
 *
 * @return [m/s/s] North acceleration.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_ax(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  32);
}

/**
 * @brief Get field ay from quadcbf_obstacle message
 *
 * @return [m/s/s] East acceleration.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_ay(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  36);
}

/**
 * @brief Get field az from quadcbf_obstacle message
 *
 * @return [m/s/s] Down acceleration.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_az(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  40);
}

/**
 * @brief Get field radius from quadcbf_obstacle message
 *
 * @return [m] Radius.
 */
static inline float mavlink_msg_quadcbf_obstacle_get_radius(const mavlink_message_t* msg)
{
    return _MAV_RETURN_float(msg,  44);
}

/**
 * @brief Decode a quadcbf_obstacle message into a struct
 *
 * @param msg The message to decode
 * @param quadcbf_obstacle C-struct to decode the message contents into
 */
static inline void mavlink_msg_quadcbf_obstacle_decode(const mavlink_message_t* msg, mavlink_quadcbf_obstacle_t* quadcbf_obstacle)
{
#if MAVLINK_NEED_BYTE_SWAP || !MAVLINK_ALIGNED_FIELDS
    quadcbf_obstacle->time_usec = mavlink_msg_quadcbf_obstacle_get_time_usec(msg);
    quadcbf_obstacle->x = mavlink_msg_quadcbf_obstacle_get_x(msg);
    quadcbf_obstacle->y = mavlink_msg_quadcbf_obstacle_get_y(msg);
    quadcbf_obstacle->z = mavlink_msg_quadcbf_obstacle_get_z(msg);
    quadcbf_obstacle->vx = mavlink_msg_quadcbf_obstacle_get_vx(msg);
    quadcbf_obstacle->vy = mavlink_msg_quadcbf_obstacle_get_vy(msg);
    quadcbf_obstacle->vz = mavlink_msg_quadcbf_obstacle_get_vz(msg);
    quadcbf_obstacle->ax = mavlink_msg_quadcbf_obstacle_get_ax(msg);
    quadcbf_obstacle->ay = mavlink_msg_quadcbf_obstacle_get_ay(msg);
    quadcbf_obstacle->az = mavlink_msg_quadcbf_obstacle_get_az(msg);
    quadcbf_obstacle->radius = mavlink_msg_quadcbf_obstacle_get_radius(msg);
    quadcbf_obstacle->target_system = mavlink_msg_quadcbf_obstacle_get_target_system(msg);
    quadcbf_obstacle->target_component = mavlink_msg_quadcbf_obstacle_get_target_component(msg);
    quadcbf_obstacle->slot = mavlink_msg_quadcbf_obstacle_get_slot(msg);
    quadcbf_obstacle->active = mavlink_msg_quadcbf_obstacle_get_active(msg);
#else
        uint8_t len = msg->len < MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN? msg->len : MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN;
        memset(quadcbf_obstacle, 0, MAVLINK_MSG_ID_QUADCBF_OBSTACLE_LEN);
    memcpy(quadcbf_obstacle, _MAV_PAYLOAD(msg), len);
#endif
}
