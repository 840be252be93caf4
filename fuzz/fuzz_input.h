/* fuzz_input.h -- what the harnesses share: the fuzzer's bytes read as a script, and the check
 * that stops a run at the first broken invariant.
 *
 * A harness reads its input as a sequence of operations (fuzz_take: one byte, 0 once the input is
 * exhausted, so every input is a complete script and the mutator can cut it anywhere).  A broken
 * invariant prints what broke and aborts: under libFuzzer that is a crash whose input is kept;
 * under the plain driver (driver.c, `make test`) the replay exits non-zero with the message.
 */
#ifndef FUZZ_INPUT_H
#define FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct {
    const uint8_t *data;
    size_t size;
    size_t at;
} fuzz_input_t;

static inline int fuzz_left(const fuzz_input_t *in)
{
    return in->at < in->size;
}

static inline uint8_t fuzz_take(fuzz_input_t *in)
{
    return in->at < in->size ? in->data[in->at++] : 0u;
}

static inline uint16_t fuzz_take16(fuzz_input_t *in)
{
    uint16_t lo = fuzz_take(in);
    return (uint16_t)(lo | (uint16_t)fuzz_take(in) << 8);
}

#define FUZZ_CHECK(cond, ...)                                                                     \
    do {                                                                                          \
        if (!(cond)) {                                                                            \
            fprintf(stderr, "%s:%d: invariant %s broken: ", __FILE__, __LINE__, #cond);           \
            fprintf(stderr, __VA_ARGS__);                                                         \
            fputc('\n', stderr);                                                                  \
            abort();                                                                              \
        }                                                                                         \
    } while (0)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#endif
