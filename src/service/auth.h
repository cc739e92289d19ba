/* auth.h -- access tokens: `Authorization: Bearer TOKEN` against a file of tokens.
 *
 *   struct auth *a = auth_load("/etc/phongd/tokens", err, sizeof err);
 *   if (!auth_check(a, header_value)) ... 401 ...
 *   auth_reload(a, err, sizeof err);   // on SIGHUP; keeps the old tokens on failure
 *   auth_free(a);
 *
 * The file holds one token a line; blank lines and lines starting with '#'
 * are skipped, surrounding spaces and a CR dropped. A token is 1 to
 * AUTH_TOKEN_MAX bytes of visible ASCII (RFC 6750's b64token and more). A
 * file with no token is valid and refuses everyone.
 *
 * Comparison is in constant time: every stored token is compared over
 * AUTH_TOKEN_MAX bytes, whatever the presented one holds, so the time tells
 * neither a token's content nor its length (only how many tokens there are).
 *
 * Threads: auth_check may run in any number of threads at once with
 * auth_reload (a read-write lock).
 */
#ifndef PHONGD_AUTH_H
#define PHONGD_AUTH_H

#include <stdbool.h>
#include <stddef.h>

#define AUTH_TOKEN_MAX 256

struct auth;

/* Reads the tokens of path. Returns NULL with a one-line message in err
 * (it names the file and the line, never a token) if it cannot be read or
 * a line is not a token. */
struct auth *auth_load(const char *path, char *err, size_t errlen);

/* Reads the file again; on failure returns -1 with err filled and keeps the
 * tokens it had. Returns the number of tokens now held. */
int auth_reload(struct auth *a, char *err, size_t errlen);

/* Is authorization (an Authorization header's value, NULL if absent) a
 * Bearer credential (scheme case-insensitive) holding one of the tokens? */
bool auth_check(struct auth *a, const char *authorization);

/* Frees a; NULL is a no-op. */
void auth_free(struct auth *a);

#endif
