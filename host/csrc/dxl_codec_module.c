/* dxl_codec_module.c -- host.dynamixel._codec, the CPython face of dxl_codec.c and of the
 * firmware's CRC.
 * The CPython API (METH_FASTCALL, no argument-parsing tables) rather than ctypes: a packet is a
 * fraction of a microsecond of C, less than ctypes' argument conversion would cost, and the
 * host's control cycle (benchmarks/bench_protocol.py) is where those microseconds show.
 * host/dynamixel/protocol.py is the only caller. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>

#include <limits.h>

#include "dxl_codec.h"

/* A stack buffer for the SYNC_WRITE parameters of a control cycle; longer ones go to the heap. */
#define SMALL_PARAMS 256

static int byte_arg(PyObject *obj, long hi, const char *what, uint8_t *out)
{
    int overflow;
    long v = PyLong_AsLongAndOverflow(obj, &overflow);
    if (v == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (overflow || v < 0 || v > hi) {
        PyErr_Format(PyExc_ValueError, "%s %R outside 0..%ld", what, obj, hi);
        return -1;
    }
    *out = (uint8_t)v;
    return 0;
}

static int check_nargs(const char *name, Py_ssize_t nargs, Py_ssize_t lo, Py_ssize_t hi)
{
    if (nargs < lo || nargs > hi) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd to %zd arguments (%zd given)", name, lo, hi,
                     nargs);
        return 0;
    }
    return 1;
}

static int get_buffer(PyObject *obj, Py_buffer *view)
{
    return PyObject_GetBuffer(obj, view, PyBUF_SIMPLE);
}

/* crc16(data, crc=0) -> int */
static PyObject *codec_crc16(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (!check_nargs("crc16", nargs, 1, 2)) {
        return NULL;
    }
    long crc = 0;
    if (nargs == 2) {
        crc = PyLong_AsLong(args[1]);
        if (crc == -1 && PyErr_Occurred()) {
            return NULL;
        }
        if (crc < 0 || crc > 0xFFFF) {
            PyErr_Format(PyExc_ValueError, "CRC register %ld outside 0..0xFFFF", crc);
            return NULL;
        }
    }
    Py_buffer data;
    if (get_buffer(args[0], &data) < 0) {
        return NULL;
    }
    crc = dxl_crc16((uint16_t)crc, data.buf, (size_t)data.len);
    PyBuffer_Release(&data);
    return PyLong_FromLong(crc);
}

/* A new bytes object of cap bytes for the caller to fill (*out) and cut with bytes_end. */
static PyObject *bytes_new(size_t cap, uint8_t **out)
{
    PyObject *b = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)cap);
    if (b != NULL) {
        *out = (uint8_t *)PyBytes_AS_STRING(b);
    }
    return b;
}

/* b cut to its first n bytes (a new bytes object, not yet shared: _PyBytes_Resize's case). */
static PyObject *bytes_end(PyObject *b, size_t n)
{
    if (_PyBytes_Resize(&b, (Py_ssize_t)n) < 0) {
        return NULL;
    }
    return b;
}

/* The packet dxl_build makes, as bytes; ValueError when LEN cannot count its parameters. */
static PyObject *packet(uint8_t id, uint8_t instruction, const uint8_t *params, size_t n)
{
    uint8_t *out;
    PyObject *b = bytes_new(10 + DXL_STUFFED_CAP(n + 1), &out);
    if (b == NULL) {
        return NULL;
    }
    size_t len = dxl_build(id, instruction, params, n, out);
    if (len == 0) {
        Py_DECREF(b);
        PyErr_Format(PyExc_ValueError,
                     "packet too long: LEN (16 bits) cannot count %zu parameter bytes", n);
        return NULL;
    }
    return bytes_end(b, len);
}

/* stuff(body, before=b"\0\0") -> bytes */
static PyObject *codec_stuff(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (!check_nargs("stuff", nargs, 1, 2)) {
        return NULL;
    }
    uint8_t before[2] = {0, 0};
    if (nargs == 2) {
        Py_buffer view;
        if (get_buffer(args[1], &view) < 0) {
            return NULL;
        }
        int ok = view.len == 2;
        if (ok) {
            memcpy(before, view.buf, 2);
        }
        PyBuffer_Release(&view);
        if (!ok) {
            PyErr_SetString(PyExc_ValueError, "before is the two LEN bytes before INST");
            return NULL;
        }
    }
    Py_buffer body;
    if (get_buffer(args[0], &body) < 0) {
        return NULL;
    }
    uint8_t *out;
    PyObject *b = bytes_new(DXL_STUFFED_CAP((size_t)body.len), &out);
    if (b != NULL) {
        b = bytes_end(b, dxl_stuff(before[0], before[1], body.buf, (size_t)body.len, out));
    }
    PyBuffer_Release(&body);
    return b;
}

/* unstuff(body) -> bytes */
static PyObject *codec_unstuff(PyObject *self, PyObject *body_obj)
{
    (void)self;
    Py_buffer body;
    if (get_buffer(body_obj, &body) < 0) {
        return NULL;
    }
    uint8_t *out;
    PyObject *b = bytes_new((size_t)body.len, &out);
    if (b != NULL) {
        b = bytes_end(b, dxl_unstuff(body.buf, (size_t)body.len, out));
    }
    PyBuffer_Release(&body);
    return b;
}

/* build_packet(dxl_id, instruction, params=b"") -> bytes */
static PyObject *codec_build_packet(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (!check_nargs("build_packet", nargs, 2, 3)) {
        return NULL;
    }
    uint8_t id, instruction;
    if (byte_arg(args[0], DXL_BROADCAST_ID, "Dynamixel ID", &id) < 0 ||
        byte_arg(args[1], 0xFF, "instruction", &instruction) < 0) {
        return NULL;
    }
    if (nargs < 3) {
        return packet(id, instruction, NULL, 0);
    }
    Py_buffer params;
    if (get_buffer(args[2], &params) < 0) {
        return NULL;
    }
    PyObject *res = packet(id, instruction, params.buf, (size_t)params.len);
    PyBuffer_Release(&params);
    return res;
}

/* The value of an exact int that fits a C long long and lo..hi, else 0 (the caller's slow path
 * takes anything else: a bool, a float, an int subclass, a number out of range). */
static int exact_in(PyObject *obj, long long lo, long long hi, long long *out)
{
    if (!PyLong_CheckExact(obj)) {
        return 0;
    }
    int overflow;
    long long v = PyLong_AsLongLongAndOverflow(obj, &overflow);
    if (overflow || v < lo || v > hi) {
        return 0;
    }
    *out = v;
    return 1;
}

/* sync_write_packet(address, size, signed, lo, hi, values) -> bytes | None: the SYNC_WRITE of an
 * item (address, size bytes, signed, range lo..hi) for values {id: raw}, when every ID is an int
 * in 0..255 and every raw an int in lo..hi that size bytes hold; else None, and the caller checks
 * and encodes them in Python (whose errors, and results, these are). */
static PyObject *codec_sync_write_packet(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (!check_nargs("sync_write_packet", nargs, 6, 6)) {
        return NULL;
    }
    long address = PyLong_AsLong(args[0]), size = PyLong_AsLong(args[1]);
    int is_signed = PyObject_IsTrue(args[2]);
    long long lo, hi;
    if (PyErr_Occurred() || is_signed < 0) {
        return NULL;
    }
    PyObject *values = args[5];
    if (address < 0 || address > 0xFFFF || size < 1 || size > 8 ||
        !exact_in(args[3], LLONG_MIN, LLONG_MAX, &lo) ||
        !exact_in(args[4], LLONG_MIN, LLONG_MAX, &hi) || !PyDict_CheckExact(values)) {
        Py_RETURN_NONE;
    }
    /* what size bytes hold, as int.to_bytes(size, "little", signed=is_signed) */
    int bits = 8 * (int)size;
    long long type_lo = is_signed ? (bits == 64 ? LLONG_MIN : -(1LL << (bits - 1))) : 0;
    long long type_hi = is_signed ? (bits == 64 ? LLONG_MAX : (1LL << (bits - 1)) - 1)
                                  : (bits >= 63 ? LLONG_MAX : (1LL << bits) - 1);
    lo = lo > type_lo ? lo : type_lo;
    hi = hi < type_hi ? hi : type_hi;
    Py_ssize_t n = PyDict_GET_SIZE(values), pos = 0;
    size_t len = 4 + (size_t)n * (1 + (size_t)size);
    uint8_t small[SMALL_PARAMS];
    uint8_t *params = len <= sizeof small ? small : PyMem_Malloc(len);
    if (params == NULL) {
        return PyErr_NoMemory();
    }
    params[0] = (uint8_t)(address & 0xFF);
    params[1] = (uint8_t)(address >> 8);
    params[2] = (uint8_t)size;
    params[3] = 0;
    uint8_t *q = params + 4;
    PyObject *key, *value, *res = NULL;
    int fast = 1;
    while (fast && PyDict_Next(values, &pos, &key, &value)) {
        long long id, raw;
        fast = exact_in(key, 0, 0xFF, &id) && exact_in(value, lo, hi, &raw);
        if (fast) {
            *q++ = (uint8_t)id;
            q = dxl_put_le(q, (uint64_t)raw, (size_t)size);
        }
    }
    res = fast ? packet(DXL_BROADCAST_ID, DXL_SYNC_WRITE, params, len) : Py_NewRef(Py_None);
    if (params != small) {
        PyMem_Free(params);
    }
    return res;
}

/* -- StatusParser --------------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    dxl_scan_t scan;
    PyTypeObject *status_type; /* a tuple subclass of (id, error, params): protocol.Status */
} Parser;

static int parser_init(Parser *self, PyObject *args, PyObject *kwds)
{
    PyObject *type;
    static char *kwlist[] = {"status_type", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O:StatusParser", kwlist, &type)) {
        return -1;
    }
    if (!PyType_Check(type) || !PyType_IsSubtype((PyTypeObject *)type, &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError, "status_type must be a tuple subclass");
        return -1;
    }
    Py_XSETREF(self->status_type, (PyTypeObject *)Py_NewRef(type));
    self->scan.off = self->scan.len = self->scan.front = 0;
    self->scan.dropped = self->scan.crc_errors = 0;
    return 0;
}

static void parser_dealloc(Parser *self)
{
    PyObject_GC_UnTrack(self);
    Py_CLEAR(self->status_type);
    PyMem_Free(self->scan.buf);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int parser_traverse(Parser *self, visitproc visit, void *arg)
{
    Py_VISIT(self->status_type); /* the type itself: a static one, not visited */
    return 0;
}

static int parser_clear_refs(Parser *self)
{
    Py_CLEAR(self->status_type);
    return 0;
}

/* feed(data): append what arrived. */
static PyObject *parser_feed(Parser *self, PyObject *data_obj)
{
    Py_buffer data;
    if (get_buffer(data_obj, &data) < 0) {
        return NULL;
    }
    dxl_scan_t *s = &self->scan;
    size_t n = (size_t)data.len;
    if (n == 0) { /* nothing to hold, and maybe no buffer yet */
        PyBuffer_Release(&data);
        Py_RETURN_NONE;
    }
    if (s->off + s->len + n > s->cap) {
        if (s->off) { /* the taken bytes' room first */
            memmove(s->buf, s->buf + s->off, s->len);
            s->off = 0;
        }
        if (s->len + n > s->cap) {
            size_t cap = s->cap ? s->cap : 512;
            while (cap < s->len + n) {
                cap *= 2;
            }
            uint8_t *buf = PyMem_Realloc(s->buf, cap);
            if (buf == NULL) {
                PyBuffer_Release(&data);
                return PyErr_NoMemory();
            }
            s->buf = buf;
            s->cap = cap;
        }
    }
    memcpy(s->buf + s->off + s->len, data.buf, n);
    s->len += n;
    PyBuffer_Release(&data);
    Py_RETURN_NONE;
}

/* The INST ERR PARAM... field of the status of `total` bytes at the front, unstuffed into plain
 * (which holds DXL_MAX_STATUS_LEN); returns its length (at least 2: INST and ERR). */
static size_t status_body(const dxl_scan_t *s, size_t total, uint8_t *plain)
{
    return dxl_unstuff(s->buf + s->off + 7, total - 9, plain);
}

/* The Status of the packet of `total` bytes at the front, taken from the buffer. */
static PyObject *take_status(Parser *self, size_t total)
{
    dxl_scan_t *s = &self->scan;
    uint8_t body[DXL_MAX_STATUS_LEN];
    size_t n = status_body(s, total, body);
    PyObject *id = PyLong_FromLong(s->buf[s->off + 4]);
    PyObject *error = PyLong_FromLong(body[1]);
    PyObject *params = PyBytes_FromStringAndSize((const char *)body + 2, (Py_ssize_t)(n - 2));
    PyObject *status = NULL;
    if (id == NULL || error == NULL || params == NULL) {
        goto fail;
    }
    /* tuple.__new__(status_type, (id, error, params)), without the argument tuple */
    status = self->status_type->tp_alloc(self->status_type, 3);
    if (status == NULL) {
        goto fail;
    }
    PyTuple_SET_ITEM(status, 0, id);
    PyTuple_SET_ITEM(status, 1, error);
    PyTuple_SET_ITEM(status, 2, params);
    dxl_scan_take(s, total);
    return status;
fail:
    Py_XDECREF(id);
    Py_XDECREF(error);
    Py_XDECREF(params);
    return NULL;
}

/* int.from_bytes(p[0 .. n), "little", signed=is_signed) */
static PyObject *int_from_le(const uint8_t *p, size_t n, int is_signed)
{
    if (n > 8) { /* wider than any control-table item: int.from_bytes itself */
        PyObject *from_bytes = PyObject_GetAttrString((PyObject *)&PyLong_Type, "from_bytes");
        PyObject *args = Py_BuildValue("(y#s)", (const char *)p, (Py_ssize_t)n, "little");
        PyObject *kw = Py_BuildValue("{s:O}", "signed", is_signed ? Py_True : Py_False);
        PyObject *res = from_bytes && args && kw ? PyObject_Call(from_bytes, args, kw) : NULL;
        Py_XDECREF(from_bytes);
        Py_XDECREF(args);
        Py_XDECREF(kw);
        return res;
    }
    uint64_t v = 0;
    for (size_t i = n; i-- > 0;) {
        v = (v << 8) | p[i];
    }
    if (is_signed && n > 0 && n < 8 && (p[n - 1] & 0x80u)) {
        v |= ~(uint64_t)0 << (8 * n); /* sign-extend */
    }
    return is_signed ? PyLong_FromLongLong((long long)v) : PyLong_FromUnsignedLongLong(v);
}

/* collect(ids, k, length, signed, alerts, out) -> the index of the first ID not taken: the
 * answers to a SYNC_READ that the buffer begins with, taken in order for ids[k:] (a tuple): each
 * one's alert bit is stored in alerts[id], and out[id] (a dict) is its params, as bytes, or as
 * the int they hold (little endian) when signed is not None.  Stops, leaving the bytes for next()
 * and the caller's waits and errors, at anything else: no complete status in front (garbage, a
 * late answer of another ID, too few bytes), one with an error or not `length` params, an ID
 * not an int.  So it drops nothing, and what the caller counts as lost while it waits for an ID
 * is as before. */
static PyObject *parser_collect(Parser *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (!check_nargs("collect", nargs, 6, 6)) {
        return NULL;
    }
    PyObject *ids = args[0], *alerts = args[4], *out = args[5];
    Py_ssize_t k = PyLong_AsSsize_t(args[1]), length = PyLong_AsSsize_t(args[2]);
    int as_int = args[3] != Py_None, is_signed = as_int ? PyObject_IsTrue(args[3]) : 0;
    if (PyErr_Occurred()) {
        return NULL;
    }
    if (!PyTuple_Check(ids) || !PyDict_Check(alerts) || !PyDict_Check(out)) {
        PyErr_SetString(PyExc_TypeError, "collect(tuple, int, int, signed, dict, dict)");
        return NULL;
    }
    if (k < 0 || length < 0) {
        PyErr_Format(PyExc_ValueError, "collect from ID %zd of %zd-byte answers", k, length);
        return NULL;
    }
    dxl_scan_t *s = &self->scan;
    for (Py_ssize_t n = PyTuple_GET_SIZE(ids); k < n; k++) {
        PyObject *id_obj = PyTuple_GET_ITEM(ids, k);
        long long id;
        size_t total;
        if (!exact_in(id_obj, 0, 0xFF, &id) || (total = dxl_scan_front(s)) == 0 ||
            s->buf[s->off + 4] != id) {
            break;
        }
        uint8_t body[DXL_MAX_STATUS_LEN];
        size_t len = status_body(s, total, body);
        uint8_t error = body[1];
        if ((error & 0x7Fu) || len - 2 != (size_t)length) {
            break;
        }
        PyObject *value = as_int ? int_from_le(body + 2, len - 2, is_signed)
                                 : PyBytes_FromStringAndSize((const char *)body + 2, length);
        if (value == NULL ||
            PyDict_SetItem(alerts, id_obj, (error & 0x80u) ? Py_True : Py_False) < 0 ||
            PyDict_SetItem(out, id_obj, value) < 0) {
            Py_XDECREF(value);
            return NULL;
        }
        Py_DECREF(value);
        dxl_scan_take(s, total);
    }
    return PyLong_FromSsize_t(k);
}

/* next() -> Status | None */
static PyObject *parser_next(Parser *self, PyObject *unused)
{
    (void)unused;
    size_t total = dxl_scan_next(&self->scan);
    if (total == 0) {
        Py_RETURN_NONE;
    }
    return take_status(self, total);
}

/* peek_id() -> the ID of the status next() would return, left in the buffer, or None */
static PyObject *parser_peek_id(Parser *self, PyObject *unused)
{
    (void)unused;
    size_t total = dxl_scan_next(&self->scan);
    if (total == 0) {
        Py_RETURN_NONE;
    }
    return PyLong_FromLong(self->scan.buf[self->scan.off + 4]);
}

static PyObject *parser_needed(Parser *self, PyObject *unused)
{
    (void)unused;
    return PyLong_FromSize_t(dxl_scan_needed(&self->scan));
}

static PyObject *parser_clear(Parser *self, PyObject *unused)
{
    (void)unused;
    self->scan.off = self->scan.len = self->scan.front = 0;
    Py_RETURN_NONE;
}

static Py_ssize_t parser_len(Parser *self)
{
    return (Py_ssize_t)self->scan.len;
}

static PyMethodDef parser_methods[] = {
    {"feed", (PyCFunction)parser_feed, METH_O, "feed(data): append the bytes that arrived"},
    {"next", (PyCFunction)parser_next, METH_NOARGS,
     "next() -> the next complete status in the buffer, or None if more bytes are needed"},
    {"peek_id", (PyCFunction)parser_peek_id, METH_NOARGS,
     "peek_id() -> the ID of the status next() would return, which stays in the buffer (the "
     "garbage before it is dropped, as next() drops it), or None if more bytes are needed"},
    {"collect", (PyCFunction)(void (*)(void))parser_collect, METH_FASTCALL,
     "collect(ids, k, length, signed, alerts, out) -> the index of the first ID not taken: the "
     "complete answers of ids[k:], in order, moved into out (see dxl_codec_module.c)"},
    {"needed", (PyCFunction)parser_needed, METH_NOARGS,
     "needed() -> how many bytes to read next: never more than the packet at the head still "
     "lacks, so that a blocking read returns as soon as that packet is complete"},
    {"clear", (PyCFunction)parser_clear, METH_NOARGS, "clear(): drop the bytes held"},
    {NULL, NULL, 0, NULL},
};

static PyMemberDef parser_members[] = {
    {"dropped", T_ULONGLONG, offsetof(Parser, scan.dropped), 0, "bytes skipped as garbage"},
    {"crc_errors", T_ULONGLONG, offsetof(Parser, scan.crc_errors), 0,
     "packets rejected for their CRC"},
    {NULL, 0, 0, 0, NULL},
};

static PySequenceMethods parser_as_sequence = {.sq_length = (lenfunc)parser_len};

static PyTypeObject ParserType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "host.dynamixel._codec.StatusParser",
    .tp_basicsize = sizeof(Parser),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "StatusParser(status_type): the incremental status-packet scanner of dxl_codec.c; "
              "len() is the number of bytes held",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)parser_init,
    .tp_dealloc = (destructor)parser_dealloc,
    .tp_traverse = (traverseproc)parser_traverse,
    .tp_clear = (inquiry)parser_clear_refs,
    .tp_methods = parser_methods,
    .tp_members = parser_members,
    .tp_as_sequence = &parser_as_sequence,
};

static PyMethodDef codec_methods[] = {
    {"crc16", (PyCFunction)(void (*)(void))codec_crc16, METH_FASTCALL,
     "crc16(data, crc=0) -> the CRC-16 register after data (firmware/core/crc16.c)"},
    {"stuff", (PyCFunction)(void (*)(void))codec_stuff, METH_FASTCALL,
     "stuff(body, before=b'\\0\\0') -> body with an FD after every FF FF FD"},
    {"unstuff", (PyCFunction)codec_unstuff, METH_O,
     "unstuff(body) -> body without the FD after every FF FF FD"},
    {"build_packet", (PyCFunction)(void (*)(void))codec_build_packet, METH_FASTCALL,
     "build_packet(dxl_id, instruction, params=b'') -> the stuffed packet with its CRC"},
    {"sync_write_packet", (PyCFunction)(void (*)(void))codec_sync_write_packet, METH_FASTCALL,
     "sync_write_packet(address, size, signed, lo, hi, values) -> the SYNC_WRITE packet of an "
     "item's raw values {id: raw}, or None when one needs Python's check and encoding"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef codec_module = {
    PyModuleDef_HEAD_INIT,
    "_codec",
    "Dynamixel Protocol 2.0 framing in C (host/csrc/dxl_codec.c, the firmware's CRC); "
    "called by host.dynamixel.protocol.",
    -1,
    codec_methods,
    NULL,
    NULL,
    NULL,
    NULL,
};

PyMODINIT_FUNC PyInit__codec(void)
{
    if (PyType_Ready(&ParserType) < 0) {
        return NULL;
    }
    PyObject *m = PyModule_Create(&codec_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddObjectRef(m, "StatusParser", (PyObject *)&ParserType) < 0 ||
        PyModule_AddIntConstant(m, "MAX_STATUS_LEN", DXL_MAX_STATUS_LEN) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
