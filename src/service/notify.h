/* notify.h -- telling the service manager how the daemon is doing: the
 * sd_notify(3) datagram protocol, written out, so that phongd links no
 * libsystemd.
 *
 *   notify_send("READY=1");      // serving: `systemctl start` returns now
 *   notify_send("RELOADING=1");  // SIGHUP: rereading the tokens ...
 *   notify_send("READY=1");      // ... done
 *   notify_send("STOPPING=1");   // SIGTERM: draining
 *
 * The manager (systemd with Type=notify) names its socket in NOTIFY_SOCKET:
 * an AF_UNIX datagram socket, a path, or an abstract name when it starts with
 * '@' (the '@' stands for the leading NUL byte). Without NOTIFY_SOCKET there
 * is no manager listening and nothing is sent. The protocol is documented in
 * sd_notify(3), "NOTES": one datagram of newline-separated VAR=value lines.
 */
#ifndef PHONGD_NOTIFY_H
#define PHONGD_NOTIFY_H

/* Sends STATE (one or more "VAR=value" lines) in one datagram to the socket
 * NOTIFY_SOCKET names. Returns 1 when it was sent, 0 when NOTIFY_SOCKET is
 * unset or empty (no manager: nothing to do), -1 with errno set when the
 * variable is malformed (EINVAL: neither '/' nor '@' first, or too long for a
 * socket address) or the send failed; the daemon goes on either way. Safe
 * from any thread; nothing is kept between calls. */
int notify_send(const char *state);

#endif
