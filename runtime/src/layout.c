/*
 * phf_record_layout(): the size of every record of phforce.h and phforce_kernels.h and the
 * offset and size of each of its fields, as this translation unit's compiler laid them out. The
 * list of records and fields is the headers' PHF_RECORD_FIELDS and PHF_KERNELS_RECORD_FIELDS
 * (generated from phforce/core/records.py with the typedefs), so the table follows the typedefs.
 */
#include "phforce.h"
#include "phforce_kernels.h"

#include <stddef.h>

#define PHF_LAYOUT_RECORD(rec) {#rec, NULL, 0, sizeof(rec)},
#define PHF_LAYOUT_FIELD(rec, field) \
    {#rec, #field, offsetof(rec, field), sizeof(((rec *)0)->field)},

static const phf_record_field phf_layout_table[] = {
    PHF_RECORD_FIELDS(PHF_LAYOUT_RECORD, PHF_LAYOUT_FIELD)
    PHF_KERNELS_RECORD_FIELDS(PHF_LAYOUT_RECORD, PHF_LAYOUT_FIELD)
};

const phf_record_field *phf_record_layout(size_t *count) {
    if (count) *count = sizeof phf_layout_table / sizeof phf_layout_table[0];
    return phf_layout_table;
}
