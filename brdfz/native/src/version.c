/* The library's own version, as built (a program linked to a shared libbrdfz can compare it with
 * the header it was compiled against). */
#include "internal.h"

unsigned brdfz_version_number(void)
{
    return BRDFZ_VERSION_NUMBER;
}

const char *brdfz_version_string(void)
{
    return BRDFZ_VERSION_STRING;
}
