/*
 * The libmodbus reference peer for edgelit's Modbus interop tests.
 *
 *   modbus_server tcp PORT        serve Modbus TCP on 127.0.0.1:PORT (0: any free port)
 *   modbus_server rtu PATH UNIT   serve Modbus RTU as unit UNIT on the serial device PATH (a pty)
 *
 * Prints "ready PORT" (tcp) or "ready PATH" (rtu) on stdout once it accepts requests, then
 * serves until killed (tcp: one client at a time, the next one after a disconnect).
 *
 * The data tables, 16 entries each, addresses 0..15 (anything past them gets libmodbus's
 * exception 0x02, illegal data address):
 *   coil i            = i % 3 == 0
 *   discrete input i  = i % 2 == 1
 *   input register i  = 1000 + i
 *   holding register i = 2000 + i
 */
#include <errno.h>
#include <modbus.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#define N 16

static modbus_mapping_t *make_mapping(void) {
    modbus_mapping_t *m = modbus_mapping_new(N, N, N, N);
    if (m == NULL) {
        fprintf(stderr, "modbus_mapping_new: %s\n", modbus_strerror(errno));
        exit(1);
    }
    for (int i = 0; i < N; i++) {
        m->tab_bits[i] = (i % 3 == 0);
        m->tab_input_bits[i] = (i % 2 == 1);
        m->tab_input_registers[i] = (uint16_t)(1000 + i);
        m->tab_registers[i] = (uint16_t)(2000 + i);
    }
    return m;
}

/* Answers requests on a connected context until the peer goes away or an error. */
static void serve(modbus_t *ctx, modbus_mapping_t *m, int rtu) {
    uint8_t query[MODBUS_MAX_ADU_LENGTH];
    for (;;) {
        int rc = modbus_receive(ctx, query);
        if (rc > 0) {
            modbus_reply(ctx, query, rc, m);
        } else if (rc == -1) {
            /* A bad CRC, a garbled or stalled request on RTU: keep serving. Anything else (a
               closed TCP peer, a hung-up pty): return. */
            if (rtu && (errno == EMBBADCRC || errno == EMBBADDATA || errno == ETIMEDOUT)) continue;
            return;
        }
    }
}

int main(int argc, char **argv) {
    if (argc >= 3 && strcmp(argv[1], "tcp") == 0) {
        int port = atoi(argv[2]);
        modbus_t *ctx = modbus_new_tcp("127.0.0.1", port);
        if (ctx == NULL) {
            fprintf(stderr, "modbus_new_tcp: %s\n", modbus_strerror(errno));
            return 1;
        }
        int listener = modbus_tcp_listen(ctx, 1);
        if (listener < 0) {
            fprintf(stderr, "modbus_tcp_listen: %s\n", modbus_strerror(errno));
            return 1;
        }
        struct sockaddr_in addr;
        socklen_t len = sizeof addr;
        getsockname(listener, (struct sockaddr *)&addr, &len);
        modbus_mapping_t *m = make_mapping();
        printf("ready %d\n", ntohs(addr.sin_port));
        fflush(stdout);
        for (;;) {
            if (modbus_tcp_accept(ctx, &listener) < 0) {
                fprintf(stderr, "modbus_tcp_accept: %s\n", modbus_strerror(errno));
                return 1;
            }
            serve(ctx, m, 0);
            modbus_close(ctx);
        }
    }
    if (argc >= 4 && strcmp(argv[1], "rtu") == 0) {
        modbus_t *ctx = modbus_new_rtu(argv[2], 9600, 'N', 8, 2);
        if (ctx == NULL) {
            fprintf(stderr, "modbus_new_rtu: %s\n", modbus_strerror(errno));
            return 1;
        }
        modbus_set_slave(ctx, atoi(argv[3]));
        if (modbus_connect(ctx) < 0) {
            fprintf(stderr, "modbus_connect %s: %s\n", argv[2], modbus_strerror(errno));
            return 1;
        }
        modbus_mapping_t *m = make_mapping();
        printf("ready %s\n", argv[2]);
        fflush(stdout);
        serve(ctx, m, 1);
        return 0;
    }
    fprintf(stderr, "usage: %s tcp PORT | rtu PATH UNIT\n", argv[0]);
    return 2;
}
