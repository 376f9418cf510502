/*
 * The blob reader (the layout is in robot_blocks.h; the writer is
 * control/blob.py) and the blocks' error texts.
 */
#include <stdint.h>
#include <string.h>

#include "robot_blocks.h"

static const char MAGIC[8] = {'L', 'R', 'B', 'L', 'O', 'B', '1', '\0'};

static uint32_t u32(const unsigned char *b) { /* little-endian, whatever the host */
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static int little_endian_host(void) {
    const uint16_t one = 1;
    return *(const unsigned char *)&one == 1;
}

/* Walks the sections; with name, returns the one of that name (NULL if absent). */
static const double *walk(const void *blob, size_t size, const char *name, int *rows, int *cols, int *status) {
    const unsigned char *b = blob;
    *status = LR_E_BLOB;
    if (!blob || size < 16 || memcmp(b, MAGIC, 8) || u32(b + 8) != LR_BLOB_VERSION || !little_endian_host())
        return NULL;
    if ((uintptr_t)blob % 8) { *status = LR_E_ALIGN; return NULL; }
    const uint32_t count = u32(b + 12);
    size_t at = 16;
    for (uint32_t s = 0; s < count; ++s) {
        if (size - at < 24) return NULL;
        const unsigned char *head = b + at;
        const uint64_t r = u32(head + 16), c = u32(head + 20), bytes = 8 * r * c;
        at += 24;
        if (bytes > size - at) return NULL;
        if (name && !strncmp((const char *)head, name, 16)) {
            *status = 0;
            if (rows) *rows = (int)r;
            if (cols) *cols = (int)c;
            return (const double *)(b + at);
        }
        at += bytes;
    }
    *status = name ? LR_E_SECTION : 0;
    return NULL;
}

int lr_blob_check(const void *blob, size_t size) {
    int status;
    walk(blob, size, NULL, NULL, NULL, &status);
    return status;
}

const double *lr_blob_section(const void *blob, size_t size, const char *name, int *rows, int *cols) {
    int status;
    return walk(blob, size, name, rows, cols, &status);
}

const char *lr_error_text(int code) {
    switch (code) {
    case LR_OK: return "no error";
    case LR_E_BLOB: return "not a controller data blob of this version (magic, version or sizes)";
    case LR_E_SECTION: return "a section of the blob is missing or has the wrong shape";
    case LR_E_SETTINGS: return "a setting is out of range";
    case LR_E_OFF_SAMPLE: return "not a sample instant and no reference row given";
    case LR_E_MODEL: return "the model cannot be evaluated there (singular, or the mechanism cannot close)";
    case LR_E_HISTORY: return "the sensors' delay line is full";
    case LR_E_ALIGN: return "the blob is not 8-byte aligned";
    default: return "unknown error";
    }
}
