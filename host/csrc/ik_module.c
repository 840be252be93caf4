/* ik_module.c -- host._ik, the CPython face of ik.c.  The CPython API rather than ctypes (which
 * sim_device._native uses): one solve is a few microseconds of C, and ctypes' argument
 * conversion would cost more than that; buffers arrive through the buffer protocol, so the module
 * needs no numpy headers.  host/arm/ik.py is the only caller and passes float64 / bool / int64 arrays,
 * C-contiguous; the sizes are checked here. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>

#include "ik.h"

#define CAPSULE_NAME "host._ik.chain"
/* per joint, in host/arm/ik.py's order: a, alpha, d, theta_offset, prismatic, q_min, q_max */
#define LINK_FIELDS 7

static void chain_free(PyObject *capsule)
{
    PyMem_Free(PyCapsule_GetPointer(capsule, CAPSULE_NAME));
}

/* chain(modified, links, tool) -> capsule: links (n, 7) float64, tool (4, 4) float64. */
static PyObject *ik_chain(PyObject *self, PyObject *args)
{
    (void)self;
    int modified;
    Py_buffer links, tool;
    if (!PyArg_ParseTuple(args, "py*y*", &modified, &links, &tool)) {
        return NULL;
    }
    PyObject *out = NULL;
    Py_ssize_t n = links.len / (Py_ssize_t)(LINK_FIELDS * sizeof(double));
    if (links.len != n * (Py_ssize_t)(LINK_FIELDS * sizeof(double)) || n < 1 ||
        n > HB_IK_MAX_JOINTS || tool.len != 16 * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError,
                     "numerical IK takes chains of 1 to %d joints (links (n, %d), tool (4, 4))",
                     HB_IK_MAX_JOINTS, LINK_FIELDS);
        goto done;
    }
    hb_ik_chain_t *c = PyMem_Calloc(1, sizeof *c);
    if (c == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const double *p = links.buf, *T = tool.buf;
    c->n = (int)n;
    c->modified = modified;
    for (int j = 0; j < c->n; j++, p += LINK_FIELDS) {
        c->link[j] = (dh_link_t){.a = p[0], .ca = cos(p[1]), .sa = sin(p[1]), .d = p[2],
                                 .theta_offset = p[3], .prismatic = p[4] != 0.0};
        c->q_min[j] = p[5];
        c->q_max[j] = p[6];
    }
    for (int r = 0; r < 3; r++) {
        for (int k = 0; k < 4; k++) {
            c->tool[r][k] = T[4 * r + k];
        }
    }
    out = PyCapsule_New(c, CAPSULE_NAME, chain_free);
    if (out == NULL) {
        PyMem_Free(c);
    }
done:
    PyBuffer_Release(&links);
    PyBuffer_Release(&tool);
    return out;
}

/* solve(chain, goals, q0, q_out, error, success, iterations, pose, seeds, max_iter, tol, damping,
 *       seed): B targets (goals (B, 4, 4) or (B, 3)) from q0 (B, n), into q_out (B, n) float64,
 * error (B,) float64, success (B,) bool, iterations (B,) int64. */
static PyObject *ik_solve(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *capsule;
    Py_buffer goals, q0, q_out, error, success, iterations;
    hb_ik_options_t opt;
    unsigned long long seed;
    if (!PyArg_ParseTuple(args, "Oy*y*w*w*w*w*piiddK", &capsule, &goals, &q0, &q_out, &error,
                          &success, &iterations, &opt.pose, &opt.seeds, &opt.max_iter, &opt.tol,
                          &opt.damping, &seed)) {
        return NULL;
    }
    PyObject *out = NULL;
    opt.seed = (uint64_t)seed;
    const hb_ik_chain_t *c = PyCapsule_GetPointer(capsule, CAPSULE_NAME);
    if (c == NULL) {
        goto done;
    }
    Py_ssize_t goal_doubles = opt.pose ? 16 : 3, d = (Py_ssize_t)sizeof(double);
    Py_ssize_t B = goals.len / (goal_doubles * d);
    if (goals.len != B * goal_doubles * d || q0.len != B * c->n * d || q_out.len != q0.len ||
        error.len != B * d || success.len != B || iterations.len != B * 8) {
        PyErr_SetString(PyExc_ValueError, "IK buffers of mismatched sizes");
        goto done;
    }
    const double *g = goals.buf, *q_start = q0.buf;
    double *q = q_out.buf, *err = error.buf;
    unsigned char *ok = success.buf;
    int64_t *steps = iterations.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t b = 0; b < B; b++) {
        hb_ik_result_t r = hb_ik_solve(c, &opt, g + b * goal_doubles, q_start + b * c->n,
                                       q + b * c->n);
        err[b] = r.error;
        ok[b] = (unsigned char)r.success;
        steps[b] = r.iterations;
    }
    Py_END_ALLOW_THREADS
    out = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&goals);
    PyBuffer_Release(&q0);
    PyBuffer_Release(&q_out);
    PyBuffer_Release(&error);
    PyBuffer_Release(&success);
    PyBuffer_Release(&iterations);
    return out;
}

static PyMethodDef ik_methods[] = {
    {"chain", ik_chain, METH_VARARGS, "chain(modified, links (n, 7), tool (4, 4)) -> capsule"},
    {"solve", ik_solve, METH_VARARGS,
     "solve(chain, goals, q0, q_out, error, success, iterations, pose, seeds, max_iter, tol, "
     "damping, seed)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef ik_module = {
    PyModuleDef_HEAD_INIT,
    "_ik",
    "Levenberg-Marquardt inverse kinematics in C (host/csrc/ik.c); called by host.ik.",
    -1,
    ik_methods,
    NULL,
    NULL,
    NULL,
    NULL,
};

PyMODINIT_FUNC PyInit__ik(void)
{
    PyObject *m = PyModule_Create(&ik_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddIntConstant(m, "MAX_JOINTS", HB_IK_MAX_JOINTS) < 0 ||
        PyModule_AddIntConstant(m, "RESTART_WIDTH", HB_IK_RESTART_WIDTH) < 0 ||
        PyModule_AddIntConstant(m, "SLOW_STEPS", HB_IK_SLOW_STEPS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
