/* Everything bus binds from liblcm: the core API and the event log API. */
#include <lcm/lcm.h>
#include <lcm/eventlog.h>
