/* Entry points for benches/codec.rs into the C that `lcm-gen -c` emits for shoal's schemas.
 *
 * A message is built once as a C struct (decoded from bytes the Rust side encoded, so both
 * sides hold the same content); the timed functions then only encode or decode, as a C user of
 * lcm-gen would: size + malloc + encode + free (like Rust's `encode() -> Vec`), encode into a
 * caller's buffer, and decode + cleanup (like Rust's `decode` then drop). */

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "shoal_obstacle_list_t.h"
#include "shoal_path_t.h"
#include "shoal_pose_t.h"

#define SHOAL_CBENCH(short_name, T)                                                         \
    /* A heap struct decoded from `buf`, or NULL if the bytes are not a valid T. */          \
    void *shoal_cbench_##short_name##_from_bytes(const uint8_t *buf, int len)                \
    {                                                                                        \
        T *msg = (T *)calloc(1, sizeof(T));                                                  \
        if (!msg)                                                                            \
            return NULL;                                                                     \
        int n = T##_decode(buf, 0, len, msg);                                                \
        if (n != len) {                                                                      \
            /* A failed lcm-gen decode leaves uninitialised pointers: leak rather than free. */\
            if (n >= 0)                                                                      \
                T##_decode_cleanup(msg);                                                     \
            free(msg);                                                                       \
            return NULL;                                                                     \
        }                                                                                    \
        return msg;                                                                          \
    }                                                                                        \
                                                                                             \
    void shoal_cbench_##short_name##_free(void *msg)                                         \
    {                                                                                        \
        if (msg) {                                                                           \
            T##_decode_cleanup((T *)msg);                                                    \
            free(msg);                                                                       \
        }                                                                                    \
    }                                                                                        \
                                                                                             \
    int shoal_cbench_##short_name##_encoded_size(const void *msg)                            \
    {                                                                                        \
        return T##_encoded_size((const T *)msg);                                             \
    }                                                                                        \
                                                                                             \
    /* Encodes into the caller's buffer; returns the byte count or < 0. */                   \
    int shoal_cbench_##short_name##_encode_into(const void *msg, uint8_t *buf, int maxlen)   \
    {                                                                                        \
        return T##_encode(buf, 0, maxlen, (const T *)msg);                                   \
    }                                                                                        \
                                                                                             \
    /* Sizes, allocates, encodes and frees, as T_publish does; returns the last byte so the  \
     * work cannot be optimised away, or < 0 on error. */                                    \
    int shoal_cbench_##short_name##_encode_alloc(const void *msg)                            \
    {                                                                                        \
        int size = T##_encoded_size((const T *)msg);                                         \
        uint8_t *buf = (uint8_t *)malloc(size);                                              \
        if (!buf)                                                                            \
            return -1;                                                                       \
        int n = T##_encode(buf, 0, size, (const T *)msg);                                    \
        int last = n > 0 ? buf[n - 1] : n;                                                   \
        free(buf);                                                                           \
        return last;                                                                         \
    }                                                                                        \
                                                                                             \
    /* Decodes into a stack struct and releases it; returns the byte count or < 0. */        \
    int shoal_cbench_##short_name##_decode(const uint8_t *buf, int len)                      \
    {                                                                                        \
        T msg;                                                                               \
        memset(&msg, 0, sizeof(msg));                                                        \
        int n = T##_decode(buf, 0, len, &msg);                                               \
        if (n >= 0) /* see _from_bytes */                                                    \
            T##_decode_cleanup(&msg);                                                        \
        return n;                                                                            \
    }

SHOAL_CBENCH(pose, shoal_pose_t)
SHOAL_CBENCH(obstacle_list, shoal_obstacle_list_t)
SHOAL_CBENCH(path, shoal_path_t)
