/*
 * Raw liblcm baseline for benches/bus.rs: the same publish/subscribe work the Rust wrapper
 * does, written directly against liblcm. The handler does the minimum a C user must do to see
 * a message: count it and read its length. Everything runs on the calling thread (the caller
 * dispatches with cbench_handle_timeout), exactly like bus's manual dispatch mode.
 */
#include <stdint.h>
#include <stdlib.h>
#include <lcm/lcm.h>

typedef struct {
    lcm_t *lcm;
    lcm_subscription_t *sub;
    uint64_t received;
    uint64_t bytes;
} cbench_t;

static void on_message(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    cbench_t *b = (cbench_t *)user;
    b->received += 1;
    b->bytes += rbuf->data_size;
}

cbench_t *cbench_new(const char *url, const char *channel_regex)
{
    cbench_t *b = (cbench_t *)calloc(1, sizeof(cbench_t));
    if (!b)
        return NULL;
    b->lcm = lcm_create(url);
    if (!b->lcm) {
        free(b);
        return NULL;
    }
    b->sub = lcm_subscribe(b->lcm, channel_regex, on_message, b);
    if (!b->sub) {
        lcm_destroy(b->lcm);
        free(b);
        return NULL;
    }
    /* Same setting as the wrapper: liblcm never drops on its side. */
    lcm_subscription_set_queue_capacity(b->sub, 0);
    return b;
}

int cbench_publish(cbench_t *b, const char *channel, const void *data, unsigned int len)
{
    return lcm_publish(b->lcm, channel, data, len);
}

int cbench_handle_timeout(cbench_t *b, int timeout_ms)
{
    return lcm_handle_timeout(b->lcm, timeout_ms);
}

uint64_t cbench_received(const cbench_t *b) { return b->received; }

uint64_t cbench_bytes(const cbench_t *b) { return b->bytes; }

void cbench_free(cbench_t *b)
{
    if (!b)
        return;
    lcm_unsubscribe(b->lcm, b->sub);
    lcm_destroy(b->lcm);
    free(b);
}
