/* Test-only stand-in for bcryptprimitives.dll, for Wine versions that lack it (Wine 8.0 does).
 *
 * Rust's std for Windows (1.78 and later) imports ProcessPrng from bcryptprimitives.dll, which
 * every Windows 10 and later has; the FMU binaries and cosim-host.exe therefore do not load under
 * a Wine without it. xtask/src/win64.rs compiles this file with MinGW-w64 and copies the DLL into
 * the throwaway WINEPREFIX's system32 only when the Wine installation has no bcryptprimitives.dll
 * of its own. It is never shipped in an FMU. ProcessPrng forwards to BCryptGenRandom (bcrypt.dll,
 * which Wine has), with the system-preferred RNG, as ProcessPrng's documented contract allows.
 */
#include <windows.h>
#include <bcrypt.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG chunk = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (BCryptGenRandom(NULL, data, chunk, BCRYPT_USE_SYSTEM_PREFERRED_RNG) != 0) {
            return FALSE;
        }
        data += chunk;
        len -= chunk;
    }
    return TRUE;
}
