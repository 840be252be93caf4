/* control_module.c -- makes host._control an importable CPython module.  Its functions are not
 * Python callables: host/arm/impedance.py loads the C entry points (impedance.h) with ctypes from
 * this module's file, and hands hb_imp_controller to sim_device's model-only loop by address. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static struct PyModuleDef control_module = {
    PyModuleDef_HEAD_INIT,
    "_control",
    "The host's controllers in C (impedance.h); bound by host.arm.impedance (ctypes).",
    -1,
    NULL,
    NULL,
    NULL,
    NULL,
    NULL,
};

PyMODINIT_FUNC PyInit__control(void)
{
    return PyModule_Create(&control_module);
}
